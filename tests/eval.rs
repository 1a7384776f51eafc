//! `aeos eval`: a held-out flight starts from the true state; the same configuration flies
//! the same bits; the cache skips what is done, flies again what changed and survives a
//! corrupt entry; bad settings and names get an error that names them.

mod common;

use std::path::Path;
use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

const TIMEOUT: Duration = Duration::from_secs(300);

/// One short flight: road tunnel (no real map), fixed-fast, Mid-360, noise seed 1, 4 s of
/// `part`.
fn eval(domain: &Domain, out: &Path, part: &str, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "eval",
        "--scenes",
        "road-tunnel",
        "--maps",
        "none",
        "--policies",
        "fixed-fast",
        "--sensors",
        "mid360-tilted",
        "--seeds",
        "1",
        "--part",
        part,
        "--seconds",
        "4",
        "--out",
        path_str(out),
    ];
    args.extend(extra);
    run_aeos(domain, &args, TIMEOUT)
}

fn flight_dir(out: &Path, part: &str) -> std::path::PathBuf {
    out.join("flights/mid360-tilted")
        .join(part)
        .join("road-tunnel/fixed-fast/seed1")
}

/// (time s, x, y, z) of each line of a TUM file.
fn tum(path: &Path) -> Vec<[f64; 4]> {
    std::fs::read_to_string(path)
        .expect("tum")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|f| f.parse().expect("number"))
                .collect();
            [v[0], v[1], v[2], v[3]]
        })
        .collect()
}

#[test]
fn a_held_out_flight_starts_from_the_truth_and_flies_the_same_bits_again() {
    let domain = Domain::new("eval_held_out", Delivery::Lossless);
    let dir = temp_dir();
    let (a, b) = (file_in(&dir, "a"), file_in(&dir, "b"));
    for out in [&a, &b] {
        let (code, stdout, stderr) = eval(&domain, out, "held-out", &[]);
        assert_eq!(code, 0, "{stdout}\n{stderr}");
    }
    let (da, db) = (flight_dir(&a, "held-out"), flight_dir(&b, "held-out"));
    let estimate = std::fs::read(da.join("estimate.tum")).expect("estimate");
    assert!(!estimate.is_empty());
    assert_eq!(
        estimate,
        std::fs::read(db.join("estimate.tum")).expect("estimate"),
        "the same configuration flew different bits"
    );
    let (truth, estimate) = (
        tum(&da.join("groundtruth.tum")),
        tum(&da.join("estimate.tum")),
    );
    // The road tunnel is 158 m at 2.4 m/s from t = 1000 s: 40 % of it is flown ~26 s in.
    assert!(
        truth[0][0] > 1020.0 && truth[0][0] < 1035.0,
        "the held-out part starts at {} s",
        truth[0][0]
    );
    let first = truth
        .iter()
        .min_by(|p, q| {
            (p[0] - estimate[0][0])
                .abs()
                .total_cmp(&(q[0] - estimate[0][0]).abs())
        })
        .expect("truth");
    let gap = ((first[1] - estimate[0][1]).powi(2)
        + (first[2] - estimate[0][2]).powi(2)
        + (first[3] - estimate[0][3]).powi(2))
    .sqrt();
    assert!(gap < 0.05, "the first estimate is {gap} m from the truth");
}

#[test]
fn the_cache_skips_what_is_done_and_flies_again_what_changed() {
    let domain = Domain::new("eval_cache", Delivery::Lossless);
    let dir = temp_dir();
    let out = file_in(&dir, "out");
    let (code, stdout, stderr) = eval(&domain, &out, "full", &[]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("(1 flown now"), "{stdout}");
    let (_, stdout, _) = eval(&domain, &out, "full", &[]);
    assert!(
        stdout.contains("(0 flown now"),
        "a rerun flew again: {stdout}"
    );

    // Any setting changes the key.
    let settings = file_in(&dir, "eval.toml");
    let text = std::fs::read_to_string("config/eval.toml").expect("config/eval.toml");
    std::fs::write(&settings, text.replace("error_m = 5.0", "error_m = 6.0")).expect("write");
    let (code, stdout, stderr) = eval(&domain, &out, "full", &["--settings", path_str(&settings)]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("(1 flown now"),
        "a changed setting was not flown: {stdout}"
    );

    // A corrupt entry is reported and flown again; the others stay.
    let cache: Vec<_> = std::fs::read_dir(out.join("cache"))
        .expect("cache")
        .map(|e| e.expect("entry").path())
        .collect();
    assert_eq!(cache.len(), 2, "{cache:?}");
    std::fs::write(&cache[0], "{ not json").expect("corrupt");
    let (code, stdout, stderr) = eval(&domain, &out, "full", &[]);
    let (code2, stdout2, stderr2) =
        eval(&domain, &out, "full", &["--settings", path_str(&settings)]);
    assert_eq!((code, code2), (0, 0), "{stderr}\n{stderr2}");
    let flown = [&stdout, &stdout2]
        .iter()
        .filter(|s| s.contains("(1 flown now"))
        .count();
    assert_eq!(flown, 1, "{stdout}\n{stdout2}");
    assert!(
        format!("{stderr}{stderr2}").contains("corrupt cache entry"),
        "{stderr}\n{stderr2}"
    );
}

#[test]
fn bad_names_and_settings_get_an_error_naming_them() {
    let domain = Domain::new("eval_bad", Delivery::Lossless);
    let dir = temp_dir();
    let out = file_in(&dir, "out");
    let run = |args: &[&str]| {
        let mut all = vec!["eval", "--out", path_str(&out)];
        all.extend(args);
        let (code, stdout, stderr) = run_aeos(&domain, &all, TIMEOUT);
        assert_ne!(code, 0, "aeos {args:?} succeeded:\n{stdout}");
        stderr
    };
    assert!(run(&["--scenes", "moon"]).contains("unknown scene \"moon\""));
    assert!(run(&["--policies", "psychic"]).contains("psychic"));
    assert!(run(&["--sensors", "kinect"]).contains("unknown sensor \"kinect\""));
    assert!(run(&["--seconds", "0"]).contains("--seconds"));
    let text = std::fs::read_to_string("config/eval.toml").expect("config/eval.toml");
    for (from, to, named) in [
        (
            "train_fraction = 0.4",
            "train_fraction = 1.5",
            "protocol.train_fraction",
        ),
        (
            "scale_factor_pct = 0.17",
            "scale_factor_pct = -1.0",
            "realism.imu.scale_factor_pct",
        ),
        ("speed_ripple = 0.01", "speed_rippel = 0.01", "speed_rippel"),
    ] {
        let settings = file_in(&dir, "bad.toml");
        std::fs::write(&settings, text.replace(from, to)).expect("write");
        let stderr = run(&["--settings", path_str(&settings)]);
        assert!(stderr.contains(named), "{to}: {stderr}");
    }
}

/// A TUM log flying along x at `speed` m/s for 30 s.
fn straight_log(path: &Path, speed: f64) {
    let lines: String = (0..=300)
        .map(|i| {
            let t = i as f64 * 0.1;
            format!("{t:.1} {:.3} 0 1.5 0 0 0 1\n", speed * t)
        })
        .collect();
    std::fs::write(path, lines).expect("write the log");
}

/// Mean speed of a TUM trajectory between its first and last pose.
fn mean_speed(trajectory: &[[f64; 4]]) -> f64 {
    let length: f64 = trajectory
        .windows(2)
        .map(|w| ((w[1][1] - w[0][1]).powi(2) + (w[1][2] - w[0][2]).powi(2)).sqrt())
        .sum();
    length / (trajectory[trajectory.len() - 1][0] - trajectory[0][0])
}

#[test]
fn a_logged_flight_s_speed_is_flown_along_the_scene_and_keys_the_cache() {
    let domain = Domain::new("eval_motion", Delivery::Lossless);
    let dir = temp_dir();
    let out = file_in(&dir, "out");
    let (slow, fast) = (file_in(&dir, "slow.tum"), file_in(&dir, "fast.tum"));
    straight_log(&slow, 1.0);
    straight_log(&fast, 2.0);
    for (log, speed) in [(&slow, 1.0), (&fast, 2.0)] {
        let (code, stdout, stderr) = eval(&domain, &out, "full", &["--motion", path_str(log)]);
        assert_eq!(code, 0, "{stdout}\n{stderr}");
        assert!(
            stdout.contains("(1 flown now"),
            "the log at {speed} m/s was not flown: {stdout}"
        );
        let truth = tum(&flight_dir(&out, "full").join("groundtruth.tum"));
        let flown = mean_speed(&truth);
        assert!(
            (flown - speed).abs() < 0.1 * speed,
            "flew {flown} m/s along the road tunnel with a log at {speed} m/s"
        );
        let report = std::fs::read_to_string(out.join("eval.md")).expect("eval.md");
        assert!(
            report.contains("the speed over time of the logged flight"),
            "{report}"
        );
    }

    let missing = file_in(&dir, "missing.tum");
    let (code, _, stderr) = eval(&domain, &out, "full", &["--motion", path_str(&missing)]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("protocol.motion_log") && stderr.contains("missing.tum"),
        "{stderr}"
    );
    let settings = file_in(&dir, "logged.toml");
    let text = std::fs::read_to_string("config/eval.toml").expect("config/eval.toml");
    std::fs::write(
        &settings,
        text.replace("motion = \"human-like\"", "motion = \"logged\""),
    )
    .expect("write");
    let (code, _, stderr) = eval(&domain, &out, "full", &["--settings", path_str(&settings)]);
    assert_ne!(code, 0);
    assert!(stderr.contains("protocol.motion_log"), "{stderr}");
}
