//! `aeos bench latency`: a recorded flight replayed at 1x into the stages under the
//! supervisor reports every stage's latency, and loses no scan.

mod common;

use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

#[test]
fn a_replayed_flight_gives_every_stages_latency() {
    let dir = temp_dir();
    let flight = file_in(&dir, "flight.mcap");
    let report = dir.path().join("report");
    let domain = Domain::new("latency", Delivery::Realtime);
    let t = Duration::from_secs(300);
    record_building_flight(&domain, 4, &flight);
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &[
            "bench",
            "latency",
            path_str(&flight),
            "--report",
            path_str(&report),
        ],
        t,
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let text = std::fs::read_to_string(report.join("report.json")).expect("report.json");
    let r: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    assert_eq!(r["scans_in_flight"], 40, "{text}");
    assert_eq!(r["dropped_scans"], 0, "{text}");
    for stage in [
        "ingest",
        "lio",
        "panorama",
        "uncertainty",
        "controller",
        "scan_to_command",
    ] {
        let l = &r["latency_us"][stage];
        assert!(l["n"].as_u64().unwrap_or(0) >= 40, "{stage}: {text}");
        let (p50, p99, max) = (l["p50"].as_u64(), l["p99"].as_u64(), l["max"].as_u64());
        assert!(p50 <= p99 && p99 <= max, "{stage}: {text}");
    }
    assert!(report.join("report.md").exists() && report.join("latency.png").exists());
    assert!(stdout.contains("| scan_to_command |"), "{stdout}");
    let left = aeos_bus::Bus::close_domain(&domain.config).expect("close");
    assert!(left.is_empty(), "shared memory left: {left:?}");
}

#[test]
fn a_missing_flight_is_named() {
    let dir = temp_dir();
    let domain = Domain::new("latencybad", Delivery::Realtime);
    let missing = dir.path().join("missing.mcap");
    let (code, _, stderr) = run_aeos(
        &domain,
        &["bench", "latency", path_str(&missing)],
        Duration::from_secs(120),
    );
    assert_ne!(code, 0);
    assert!(stderr.contains("missing.mcap"), "{stderr}");
}

#[test]
fn a_stress_run_reports_its_load_and_loses_no_scan() {
    let dir = temp_dir();
    let flight = file_in(&dir, "flight.mcap");
    let report = dir.path().join("stress");
    let domain = Domain::new("stress", Delivery::Realtime);
    let t = Duration::from_secs(300);
    record_building_flight(&domain, 3, &flight);
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &[
            "bench",
            "stress",
            path_str(&flight),
            "--cpus",
            "0",
            "--load",
            "1",
            "--report",
            path_str(&report),
        ],
        t,
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let text = std::fs::read_to_string(report.join("report.json")).expect("report.json");
    let r: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    assert_eq!(r["stress"]["cpus"], serde_json::json!([0]), "{text}");
    assert_eq!(r["stress"]["cpu_hogs"], 1, "{text}");
    assert_eq!(r["stress"]["memory_hogs"], 1, "{text}");
    assert_eq!(r["dropped_scans"], 0, "{text}");
    assert!(r["late_commands"].as_u64().is_some(), "{text}");
    assert!(stdout.contains("under stress (cores [0]"), "{stdout}");
}

#[cfg(feature = "copy-transport")]
#[test]
fn both_transports_run_the_same_flight_side_by_side() {
    let dir = temp_dir();
    let flight = file_in(&dir, "flight.mcap");
    let report = dir.path().join("both");
    let domain = Domain::new("latboth", Delivery::Realtime);
    record_building_flight(&domain, 3, &flight);
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &[
            "bench",
            "latency",
            path_str(&flight),
            "--transport",
            "both",
            "--report",
            path_str(&report),
        ],
        Duration::from_secs(300),
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let text = std::fs::read_to_string(report.join("report.json")).expect("report.json");
    let r: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    for (run, name) in [("zero_copy", "zero-copy"), ("copy", "copy")] {
        assert_eq!(r[run]["transport"], name, "{text}");
        assert_eq!(r[run]["scans_in_flight"], 30, "{text}");
        assert_eq!(r[run]["dropped_scans"], 0, "{run}: {text}");
        assert!(r[run]["bus_drops"].as_u64().is_some(), "{text}");
        assert!(report.join(name).join("report.json").exists(), "{name}");
        assert!(report.join(name).join("latency.png").exists(), "{name}");
    }
    for stage in ["ingest", "lio", "scan_to_command"] {
        let ratio = &r["copy_over_zero_copy"][stage];
        for q in ["p50", "p99", "max"] {
            assert!(
                ratio[q].as_f64().is_some_and(|x| x > 0.0),
                "{stage} {q}: {text}"
            );
        }
    }
    let markdown = std::fs::read_to_string(report.join("report.md")).expect("report.md");
    assert!(markdown.contains("| scan_to_command |"), "{markdown}");
    assert!(stdout.contains("p50 zero-copy | p50 copy"), "{stdout}");
    let sockets = format!("/tmp/aeos-{}-uds", domain.config.domain);
    assert!(!std::path::Path::new(&sockets).exists(), "{sockets} left");
    let left = aeos_bus::Bus::close_domain(&domain.config).expect("close");
    assert!(left.is_empty(), "shared memory left: {left:?}");
}

#[cfg(not(feature = "copy-transport"))]
#[test]
fn the_copy_transport_without_its_feature_says_how_to_build_it() {
    let dir = temp_dir();
    let domain = Domain::new("latnocopy", Delivery::Realtime);
    let flight = file_in(&dir, "never-read.mcap");
    for transport in ["copy", "both"] {
        let (code, stdout, stderr) = run_aeos(
            &domain,
            &[
                "bench",
                "latency",
                path_str(&flight),
                "--transport",
                transport,
            ],
            Duration::from_secs(30),
        );
        assert_ne!(code, 0, "{stdout}\n{stderr}");
        assert!(
            stderr.contains("--features copy-transport"),
            "{transport}: {stdout}\n{stderr}"
        );
    }
}
