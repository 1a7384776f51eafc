//! `aeos sim record` -> `aeos lio` -> `aeos ape`: a recorded simulated flight is run through
//! ingest and LIO offline, and its APE is read back from the tool users run.

mod common;

use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

#[test]
fn a_recorded_flight_gives_a_trajectory_close_to_the_truth() {
    let dir = temp_dir();
    let flight = file_in(&dir, "flight.mcap");
    let out = dir.path().join("lio");
    let domain = Domain::new("lio", Delivery::Realtime);
    let t = Duration::from_secs(300);
    record_building_flight(&domain, 10, &flight);
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &["lio", path_str(&flight), "--out", path_str(&out)],
        t,
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("99 poses") || stdout.contains("100 poses"),
        "{stdout}"
    );
    let json = out.join("ape.json");
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &[
            "ape",
            "--ref",
            path_str(&out.join("groundtruth.tum")),
            "--est",
            path_str(&out.join("estimate.tum")),
            "--align",
            "se3",
            "--json",
            path_str(&json),
        ],
        t,
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parse");
    let rmse = report["rmse"].as_f64().expect("rmse");
    eprintln!("building 10 s: APE rmse {rmse:.4} m\n{stdout}");
    assert!(rmse < 0.1, "APE rmse {rmse} m");
}
