//! `aeos record --split-every-s`: a long recording goes into one file per period, each a
//! complete flight log, and together they hold every message recorded (an MCAP writer keeps
//! an index entry per chunk until its file ends, so one endless file grows the recorder).

mod common;

use std::time::Duration;

use aeos_bus::Delivery;
use aeos_replay::FlightLog;
use common::*;

#[test]
fn a_split_recording_loses_nothing_and_every_part_is_a_log() {
    let domain = Domain::new("record_split", Delivery::Realtime);
    let dir = temp_dir();
    let flight = dir.path().join("flight.mcap");
    record_building_flight(&domain, 4, &flight);
    let out = dir.path().join("imu.mcap");
    let mut status = StatusWatch::new(&domain);
    let mut recorder = domain.spawn(&[
        "record",
        "--out",
        path_str(&out),
        "--topics",
        "sensor/imu",
        "--split-every-s",
        "1",
    ]);
    let (code, replay_out, stderr) = run_aeos(
        &domain,
        &["replay", path_str(&flight), "--topics", "sensor/imu"],
        Duration::from_secs(60),
    );
    assert_eq!(code, 0, "{replay_out}\n{stderr}");
    let published: u64 = replay_out
        .lines()
        .find_map(|l| l.strip_prefix("sensor/imu"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no sensor/imu count in\n{replay_out}"));
    status.wait_for_input("record", published, Duration::from_secs(30));
    recorder.signal(libc::SIGINT);
    assert!(
        recorder.wait(Duration::from_secs(30)).success(),
        "{}",
        recorder.stderr_text()
    );

    let mut parts = vec![out.clone()];
    for n in 2.. {
        let part = dir.path().join(format!("imu-{n}.mcap"));
        if !part.exists() {
            break;
        }
        parts.push(part);
    }
    assert!(
        parts.len() >= 3,
        "{} parts for a 4 s recording split every 1 s",
        parts.len()
    );
    let mut total = 0;
    for part in &parts {
        let log = FlightLog::open(part).unwrap_or_else(|e| panic!("{}: {e}", part.display()));
        total += log
            .summary()
            .topics
            .get("sensor/imu")
            .map_or(0, |t| t.messages);
    }
    assert_eq!(total, published, "messages across {} parts", parts.len());
}
