//! One pipeline per domain: a second `aeos up` in a domain that has one is refused, naming
//! the first, and the first keeps running; once it is gone the domain is free again.

mod common;

use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

#[test]
fn a_second_supervisor_in_a_domain_is_refused() {
    let dir = temp_dir();
    let config = ingest_only_up_config(&dir);
    let domain = Domain::new("owner_up", Delivery::Realtime);
    let args = ["up", "--config", path_str(&config)];
    let mut first = domain.spawn(&args);
    let stdout = first.stdout.clone();
    wait_until(
        "the first supervisor's status",
        Duration::from_secs(30),
        || {
            stdout
                .lock()
                .map(|l| l.iter().any(|line| line.contains(" alive pid ")))
                .unwrap_or(false)
        },
    );
    let (code, _, stderr) = run_aeos(&domain, &args, Duration::from_secs(20));
    assert_ne!(code, 0, "the second owner ran: {stderr}");
    assert!(
        stderr.contains("already has a pipeline")
            && stderr.contains(&format!("pid {}", first.pid())),
        "{stderr}"
    );
    first.signal(libc::SIGTERM);
    assert!(first.wait(Duration::from_secs(10)).success());
    let mut again = domain.spawn(&args);
    let stdout = again.stdout.clone();
    wait_until("the domain free again", Duration::from_secs(30), || {
        stdout
            .lock()
            .map(|l| l.iter().any(|line| line.contains(" alive pid ")))
            .unwrap_or(false)
    });
    again.signal(libc::SIGTERM);
    assert!(again.wait(Duration::from_secs(10)).success());
}
