//! (b) `kill -9` of a service under `aeos up`: it is restarted, the others keep running, the
//! lost scans show as a sequence gap, the run reports the fault and exits 4, and a clean
//! stop leaves no shared memory behind.

mod common;

use std::time::Duration;

use aeos_bus::{Bus, Delivery};
use aeos_replay::synthetic::{write_synthetic_log, SyntheticFlight};
use aeos_replay::FlightLog;
use aeos_types::MessageKind;
use common::*;

/// The pid in the newest `[up] NAME alive pid N restarts R` line, with R.
fn alive(lines: &[String], name: &str) -> Option<(u32, u32)> {
    lines.iter().rev().find_map(|line| {
        let rest = line.strip_prefix("[up] ")?;
        let mut words = rest.split_whitespace();
        if words.next()? != name || words.next()? != "alive" || words.next()? != "pid" {
            return None;
        }
        let pid = words.next()?.parse().ok()?;
        (words.next()? == "restarts").then_some(())?;
        Some((pid, words.next()?.parse().ok()?))
    })
}

#[test]
fn a_killed_service_is_restarted_and_its_gap_reported() {
    let dir = temp_dir();
    let generated = file_in(&dir, "flight.mcap");
    let recorded = file_in(&dir, "scans.mcap");
    let config = file_in(&dir, "onboard.toml");
    write_synthetic_log(
        &generated,
        &SyntheticFlight {
            duration_s: 8.0,
            ..SyntheticFlight::default()
        },
    )
    .expect("generate");
    std::fs::write(
        &config,
        format!(
            "[supervisor]\nstatus_period_s = 0.2\nrestart_backoff_initial_ms = 300\n\n\
             [[services]]\nname = \"ingest\"\n\n\
             [[services]]\nname = \"record\"\nargs = [\"record\", \"--out\", {:?}, \"--topics\", \"lidar/scan\", \"--flush-every-s\", \"0.2\"]\n",
            path_str(&recorded)
        ),
    )
    .expect("write config");

    let domain = Domain::new("b", Delivery::Realtime);
    let mut status = StatusWatch::new(&domain);
    let mut up = domain.spawn(&["up", "--config", path_str(&config)]);
    let lines = up.stdout.clone();
    let snapshot = || lines.lock().expect("lines").clone();
    wait_until("both services alive", Duration::from_secs(20), || {
        let l = snapshot();
        alive(&l, "ingest").is_some() && alive(&l, "record").is_some()
    });
    let mut replay = domain.spawn(&["replay", path_str(&generated), "--wait-subscribers", "1"]);

    // Scans flow through ingest into the recorder before ingest is killed.
    status.wait_for_input("record", 15, Duration::from_secs(30));
    let (ingest_pid, _) = alive(&snapshot(), "ingest").expect("ingest alive");
    let (record_pid, _) = alive(&snapshot(), "record").expect("record alive");
    // SAFETY: kill(2) with a pid and a signal number; no memory is involved.
    unsafe {
        libc::kill(ingest_pid as libc::pid_t, libc::SIGKILL);
    }
    wait_until(
        "ingest restarted",
        Duration::from_secs(20),
        || matches!(alive(&snapshot(), "ingest"), Some((pid, 1)) if pid != ingest_pid),
    );
    assert_eq!(
        alive(&snapshot(), "record"),
        Some((record_pid, 0)),
        "the recorder kept running"
    );

    assert!(
        replay.wait(Duration::from_secs(60)).success(),
        "{}",
        replay.stderr_text()
    );
    // What the replay sent has gone through the restarted ingest into the recorder.
    status.wait_until_settled("ingest", Duration::from_secs(30));
    status.wait_until_settled("record", Duration::from_secs(30));
    // The test's own node leaves the domain first: `aeos up` checks that it is empty.
    drop(status);
    up.signal(libc::SIGINT);
    let status = up.wait(Duration::from_secs(30));
    let stdout = up.stdout_text();
    // The run had a fault: it says so, and its exit code is not 0.
    assert_eq!(
        status.code(),
        Some(4),
        "aeos up:\n{stdout}\n{}",
        up.stderr_text()
    );
    assert!(stdout.contains("[up] 1 fault(s):"), "{stdout}");
    assert!(
        stdout.contains("ingest exited (signal 9) at ") && stdout.contains("running again"),
        "{stdout}"
    );
    assert!(stdout.contains("no shared memory left"), "{stdout}");
    assert!(Bus::shared_memory_files(&domain.config).is_empty());

    // The recorder said how many scans were missing, and the file shows the same gap.
    let gap_line = stdout
        .lines()
        .find(|l| l.starts_with("recorded ") && l.contains("sequence gap"))
        .unwrap_or_else(|| panic!("no recorder summary in:\n{stdout}"));
    let reported: u64 = gap_line
        .split('(')
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("cannot read the gap count in {gap_line:?}"));
    let log = FlightLog::open(&recorded).expect("open recording");
    let seqs: Vec<u64> = log
        .raw_records(Some(&[MessageKind::LidarScan]))
        .map(|r| {
            MessageKind::trace_of(&r.expect("clean log").data)
                .expect("trace")
                .seq
        })
        .collect();
    let missing: u64 = seqs.windows(2).map(|w| w[1].saturating_sub(w[0] + 1)).sum();
    assert!(
        missing >= 1,
        "a restart must lose at least one scan: {seqs:?}"
    );
    assert_eq!(reported, missing, "{gap_line}");
    assert!(
        seqs.len() >= 40,
        "scans before and after the restart: {}",
        seqs.len()
    );
}
