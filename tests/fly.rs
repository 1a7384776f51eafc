//! `aeos fly`: a short closed-loop flight through the supervised processes and in lockstep
//! gives the files it promises, a finite APE, no dropped scan and every stage's latency.

mod common;

use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

fn check_flight(out: &std::path::Path, stdout: &str, mode: &str) {
    for file in [
        "flight.mcap",
        "estimate.tum",
        "groundtruth.tum",
        "summary.json",
        "trajectory.png",
        "rotor.png",
        "panorama.png",
    ] {
        assert!(out.join(file).exists(), "{mode}: {file} missing\n{stdout}");
    }
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary");
    let summary: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    assert_eq!(summary["policy"], "mpc", "{text}");
    assert_eq!(summary["mode"], mode, "{text}");
    assert_eq!(summary["scene"], "road-tunnel", "{text}");
    let scans = summary["scans"].as_u64().expect("scans");
    assert!(scans >= 39, "{mode}: {scans} scans\n{text}");
    assert_eq!(summary["dropped"], 0, "{mode}: dropped scans\n{text}");
    let rmse = summary["ape_rmse_m"].as_f64().expect("an APE");
    assert!(
        rmse.is_finite() && rmse < 0.05,
        "{mode}: APE rmse {rmse} m\n{text}"
    );
    assert!(
        summary["length_m"].as_f64().expect("length") > 2.0,
        "{text}"
    );
    for stage in [
        "ingest",
        "lio",
        "panorama",
        "uncertainty",
        "controller",
        "scan_to_command",
    ] {
        let latency = &summary["latency_us"][stage];
        let n = latency["n"].as_u64().unwrap_or(0);
        assert!(
            n + 1 >= scans,
            "{mode}: {stage} latency has {n} samples of {scans}\n{text}"
        );
        assert!(latency["p50"].as_u64().unwrap_or(0) <= latency["max"].as_u64().unwrap_or(0));
    }
    assert!(stdout.contains("APE (se3): rmse"), "{stdout}");
}

#[test]
fn a_lockstep_flight_writes_its_report() {
    let dir = temp_dir();
    let out = dir.path().join("fly");
    let domain = Domain::new("flylock", Delivery::Realtime);
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &[
            "fly",
            "--lockstep",
            "--duration",
            "4",
            "--out",
            path_str(&out),
        ],
        Duration::from_secs(300),
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    check_flight(&out, &stdout, "lockstep");
}

#[test]
fn a_process_flight_writes_its_report_and_leaves_no_shared_memory() {
    let dir = temp_dir();
    let out = dir.path().join("fly");
    let domain = Domain::new("flyproc", Delivery::Realtime);
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &["fly", "--duration", "4", "--out", path_str(&out)],
        Duration::from_secs(300),
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    check_flight(&out, &stdout, "processes");
    let left = aeos_bus::Bus::close_domain(&domain.config).expect("close");
    assert!(left.is_empty(), "shared memory left: {left:?}");
}

#[test]
fn a_bad_policy_is_named_with_the_valid_ones() {
    let dir = temp_dir();
    let domain = Domain::new("flybad", Delivery::Realtime);
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &[
            "fly",
            "--policy",
            "sideways",
            "--out",
            path_str(&dir.path().join("x")),
        ],
        Duration::from_secs(60),
    );
    assert_ne!(code, 0, "{stdout}");
    assert!(
        stderr.contains("sideways") && stderr.contains("fixed-fast"),
        "{stderr}"
    );
}

#[test]
fn bench_policies_averages_over_the_seeds_it_is_given() {
    let out = tempfile::tempdir().expect("temp dir");
    let result = std::process::Command::new(AEOS)
        .args([
            "bench",
            "policies",
            "--scenes",
            "cave",
            "--policies",
            "fixed-slow,mpc",
            "--seconds",
            "2",
            "--seeds",
            "1,2",
            "--out",
        ])
        .arg(out.path())
        .output()
        .expect("run aeos");
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(stdout.contains("mean over seed(s) 1, 2"), "{stdout}");
    let row = stdout
        .lines()
        .find(|l| l.starts_with("| cave |"))
        .expect("a cave row");
    assert_eq!(row.matches('(').count(), 2, "{row}");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("policies.json")).expect("policies.json"),
    )
    .expect("valid JSON");
    let flights = json.as_array().expect("an array");
    assert_eq!(flights.len(), 4);
    // The APE in the table is the mean of the two seeds' flights.
    let apes: Vec<f64> = flights
        .iter()
        .filter(|f| f["summary"]["policy"] == "fixed-slow")
        .map(|f| f["summary"]["ape_rmse_m"].as_f64().expect("an APE"))
        .collect();
    let mean = (apes[0] + apes[1]) / 2.0;
    assert!(row.contains(&format!("{mean:.3} (")), "{row} vs {mean}");
    for seed in ["1", "2"] {
        assert!(out
            .path()
            .join(seed)
            .join("cave")
            .join("mpc")
            .join("summary.json")
            .exists());
    }
}
