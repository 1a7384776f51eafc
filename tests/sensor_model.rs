//! A flight log records the sensor model it was flown with, and `aeos lio` processes it
//! with that model: on a narrow70 flight it gives the estimate the same flight gives in
//! `aeos fly --lockstep`. A log that records none is processed with the default sensor,
//! and a warning names it.

mod common;

use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

const TIMEOUT: Duration = Duration::from_secs(300);

fn run_ok(domain: &Domain, args: &[&str]) -> (String, String) {
    let (code, stdout, stderr) = run_aeos(domain, args, TIMEOUT);
    assert_eq!(code, 0, "aeos {args:?}\n{stdout}\n{stderr}");
    (stdout, stderr)
}

#[test]
fn lio_on_a_narrow70_log_gives_the_lockstep_flights_estimate() {
    let domain = Domain::new("sensor_n70", Delivery::Lossless);
    let dir = temp_dir();
    let log = file_in(&dir, "n70.mcap");
    let (lio_out, fly_out) = (file_in(&dir, "lio"), file_in(&dir, "fly"));
    let flight = [
        "--scene",
        "cave",
        "--sensor",
        "narrow70",
        "--policy",
        "fixed-fast",
    ];
    let mut record = vec!["sim", "record", "--duration", "6", "--out", path_str(&log)];
    record.extend(flight);
    run_ok(&domain, &record);
    let (_, stderr) = run_ok(
        &domain,
        &["lio", path_str(&log), "--out", path_str(&lio_out)],
    );
    assert!(
        !stderr.contains("records no sensor model"),
        "the log records its sensor\n{stderr}"
    );
    let mut fly = vec![
        "fly",
        "--lockstep",
        "--duration",
        "6",
        "--out",
        path_str(&fly_out),
    ];
    fly.extend(flight);
    run_ok(&domain, &fly);
    let from_lio = std::fs::read(lio_out.join("estimate.tum")).expect("lio's estimate");
    let from_fly = std::fs::read(fly_out.join("estimate.tum")).expect("fly's estimate");
    assert!(from_lio.len() > 1000, "{} bytes", from_lio.len());
    assert!(
        from_lio == from_fly,
        "aeos lio and aeos fly --lockstep differ on the same narrow70 flight"
    );
    // Told the wrong sensor, the odometry runs with the Mid-360's mounting and diverges.
    let wrong_out = file_in(&dir, "wrong");
    let (_, stderr) = run_ok(
        &domain,
        &[
            "lio",
            path_str(&log),
            "--sensor",
            "mid360-tilted",
            "--out",
            path_str(&wrong_out),
        ],
    );
    assert!(
        stderr.contains("recorded with sensor \"narrow70\""),
        "{stderr}"
    );
    let wrong = std::fs::read(wrong_out.join("estimate.tum")).expect("an estimate");
    assert!(wrong != from_lio, "--sensor did not change the mounting");
}

#[test]
fn a_log_without_a_sensor_model_gets_the_default_sensor_and_a_warning() {
    let domain = Domain::new("sensor_none", Delivery::Lossless);
    let dir = temp_dir();
    let log = file_in(&dir, "synthetic.mcap");
    run_ok(
        &domain,
        &[
            "log",
            "synthetic",
            "--out",
            path_str(&log),
            "--duration",
            "2",
        ],
    );
    let out = file_in(&dir, "lio");
    let (_, stderr) = run_ok(&domain, &["lio", path_str(&log), "--out", path_str(&out)]);
    assert!(
        stderr.contains("records no sensor model")
            && stderr.contains("default sensor \"mid360-tilted\""),
        "no warning naming the default sensor\n{stderr}"
    );
    assert!(out.join("estimate.tum").exists());
}
