//! A file written by `aeos record` opens with the official Python MCAP reader (CRCs
//! validated) and its point clouds decode as `foxglove.PointCloud`.
//!
//! Needs `AEOS_PYTHON`: a Python with `scripts/requirements-check.txt` installed, as
//! `scripts/test` sets up. Without it the test says so and passes, except under CI, where
//! it fails.

mod common;

use std::process::Command;

use aeos_bus::Delivery;
use aeos_replay::synthetic::{write_synthetic_log, SyntheticFlight};
use common::*;

#[test]
fn the_python_mcap_reader_validates_a_recording_and_decodes_its_point_clouds() {
    let Some(python) = std::env::var_os("AEOS_PYTHON") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set AEOS_PYTHON (see scripts/test)"
        );
        eprintln!("SKIPPED: AEOS_PYTHON is not set; run scripts/test to check with Python's mcap");
        return;
    };
    let dir = temp_dir();
    let generated = file_in(&dir, "flight.mcap");
    let recorded = file_in(&dir, "recorded.mcap");
    write_synthetic_log(
        &generated,
        &SyntheticFlight {
            duration_s: 1.0,
            ..SyntheticFlight::default()
        },
    )
    .expect("generate");
    let domain = Domain::new("py", Delivery::Lossless);
    // 1 s: 100 packets and 10 scans, the last released when ingest stops.
    replay_through_ingest_into_recorder(
        &domain,
        &generated,
        &recorded,
        "sensor/lidar,lidar/scan",
        1,
        (100 + 9, 100 + 10),
    );

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_mcap.py");
    let output = Command::new(python)
        .arg(script)
        .arg(&recorded)
        .output()
        .expect("run python");
    let report = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "check_mcap.py failed:\n{report}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(report.contains("\"foxglove/lidar/scan\": 10"), "{report}");
    assert!(report.contains("\"lidar/scan\": 10"), "{report}");
    assert!(report.contains("\"point_clouds\": 110"), "{report}");
}
