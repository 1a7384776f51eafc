//! A stop request is never lost: SIGTERM or SIGINT followed at once by the SIGCONT that
//! systemd and `timeout` send still stops a stage and the supervisor, cleanly.

mod common;

use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

/// Starts `aeos args`, waits until `ready` shows in its output, sends `signal` and then
/// SIGCONT, and checks that it exits by itself with success.
fn stops_despite_sigcont(test: &str, args: &[&str], ready: &str, signal: libc::c_int) {
    let domain = Domain::new(test, Delivery::Realtime);
    let mut proc = domain.spawn(args);
    let (stdout, stderr) = (proc.stdout.clone(), proc.stderr.clone());
    wait_until(ready, Duration::from_secs(30), || {
        let seen = |lines: &std::sync::Mutex<Vec<String>>| {
            lines
                .lock()
                .map(|l| l.iter().any(|line| line.contains(ready)))
                .unwrap_or(false)
        };
        seen(&stdout) || seen(&stderr)
    });
    proc.signal(signal);
    proc.signal(libc::SIGCONT);
    // Panics (after a kill) if the stop was lost.
    let status = proc.wait(Duration::from_secs(10));
    assert!(
        status.success(),
        "`aeos {}` ended with {status:?}\n{}",
        args.join(" "),
        proc.stderr_text()
    );
}

#[test]
fn lio_stops_on_sigterm_then_sigcont() {
    stops_despite_sigcont(
        "stop_lio_term",
        &["service", "lio"],
        "lio: running",
        libc::SIGTERM,
    );
}

#[test]
fn lio_stops_on_sigint_then_sigcont() {
    stops_despite_sigcont(
        "stop_lio_int",
        &["service", "lio"],
        "lio: running",
        libc::SIGINT,
    );
}

#[test]
fn ingest_stops_on_sigterm_then_sigcont() {
    stops_despite_sigcont(
        "stop_ingest",
        &["service", "ingest"],
        "ingest: running",
        libc::SIGTERM,
    );
}

#[test]
fn up_stops_on_sigterm_then_sigcont() {
    let dir = temp_dir();
    let config = ingest_only_up_config(&dir);
    stops_despite_sigcont(
        "stop_up",
        &["up", "--config", path_str(&config)],
        " alive pid ",
        libc::SIGTERM,
    );
}
