//! A stage killed during `aeos fly` (the report's repro: `kill -9` of the LIO): the flight
//! goes on, the restarted LIO goes on from its journaled state instead of the origin (the
//! report: APE 18.7 m against 0.05 m unfaulted), and the summary and exit code say it had a
//! fault.

mod common;

use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

/// The pid of the `aeos service NAME` process of `domain`, if one runs.
fn service_pid(domain: &str, name: &str) -> Option<i32> {
    let wanted_args = format!("service\0{name}\0");
    let wanted_env = format!("AEOS_DOMAIN={domain}\0");
    std::fs::read_dir("/proc")
        .ok()?
        .flatten()
        .find_map(|entry| {
            let pid: i32 = entry.file_name().to_str()?.parse().ok()?;
            let args = std::fs::read(entry.path().join("cmdline")).ok()?;
            let env = std::fs::read(entry.path().join("environ")).ok()?;
            let has = |hay: &[u8], needle: &str| {
                hay.windows(needle.len()).any(|w| w == needle.as_bytes())
            };
            (has(&args, &wanted_args) && has(&env, &wanted_env)).then_some(pid)
        })
}

#[test]
fn a_flight_with_a_killed_stage_reports_the_fault_and_exits_non_zero() {
    let dir = temp_dir();
    let out = dir.path().join("fly");
    let domain = Domain::new("fault", Delivery::Realtime);
    let mut fly = domain.spawn(&["fly", "--duration", "12", "--out", path_str(&out)]);
    let mut lio = None;
    wait_until("a lio process", Duration::from_secs(30), || {
        lio = service_pid(&domain.config.domain, "lio");
        lio.is_some()
    });
    let lio = lio.expect("found");
    // Well into the flight, so that the LIO has a state to journal.
    std::thread::sleep(Duration::from_secs(4));
    // SAFETY: kill(2) with a pid and a signal number; no memory is involved.
    unsafe {
        libc::kill(lio, libc::SIGKILL);
    }
    let status = fly.wait(Duration::from_secs(120));
    let stdout = fly.stdout_text();
    assert_eq!(status.code(), Some(4), "{stdout}\n{}", fly.stderr_text());
    assert!(stdout.contains("FAULTED: 1 stage exit(s)"), "{stdout}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).expect("summary.json"),
    )
    .expect("JSON");
    let faults = summary["faults"].as_array().expect("faults");
    assert_eq!(faults.len(), 1, "{summary}");
    let fault = faults[0].as_str().unwrap_or_default();
    assert!(fault.starts_with("lio exited (signal 9) at "), "{fault}");
    let ape = summary["ape_rmse_m"].as_f64().expect("an APE");
    eprintln!("APE of the faulted flight: {ape:.3} m");
    assert!(ape < 0.5, "the restarted LIO lost the pose: APE {ape:.3} m");
    assert!(
        fly.stderr_text()
            .contains("going on from the last journaled state"),
        "{}",
        fly.stderr_text()
    );
}
