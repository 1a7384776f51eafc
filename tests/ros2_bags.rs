//! ROS 2 bags against third-party tools. A simulated flight goes out as a bag
//! (`aeos export-bag`), is read and written again by the `rosbags` Python library with its
//! own CDR serialiser (the LiDAR once as livox_ros_driver2's PointCloud2, once as its
//! CustomMsg), and comes back in (`aeos import-bag`) equal to the original, point for point.
//! evo reads the exported odometry, and a real bag written by other tools is read.
//!
//! Needs `AEOS_PYTHON` (rosbags and evo, from `scripts/requirements-check.txt`, as
//! `scripts/test` sets up). Without it the test says so and passes, except under CI.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use aeos_bus::Delivery;
use aeos_replay::{FlightLog, MessageBuf};
use aeos_types::{LidarPacket, MessageKind, RawEncoder, RawImu};
use common::*;

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_ros2_bag.py");
const TURTLEBOT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/logs/nav2_turtlebot.mcap"
);

fn python() -> Option<PathBuf> {
    match std::env::var_os("AEOS_PYTHON") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must set AEOS_PYTHON (see scripts/test)"
            );
            eprintln!("SKIPPED: AEOS_PYTHON is not set; run scripts/test");
            None
        }
    }
}

fn run_python(python: &Path, args: &[&str]) -> String {
    let output = Command::new(python)
        .args(args)
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    assert!(
        output.status.success(),
        "{args:?} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

/// `evo_traj bag2 BAG TOPIC --save_as_tum` (evo installed beside the Python) in a fresh
/// `dir`; returns the TUM file it wrote.
fn evo_bag_to_tum(python: &Path, bag: &Path, topic: &str, dir: &Path) -> PathBuf {
    std::fs::create_dir(dir).expect("mkdir");
    let evo = Command::new(python.with_file_name("evo_traj"))
        .args(["bag2", path_str(bag), topic, "--save_as_tum"])
        .current_dir(dir)
        .output()
        .expect("run evo_traj");
    assert!(
        evo.status.success(),
        "{}",
        String::from_utf8_lossy(&evo.stderr)
    );
    dir.join(format!(
        "{}.tum",
        topic.trim_start_matches('/').replace('/', "_")
    ))
}

/// Each message of these kinds, as (kind, sensor time, bytes from the time on): the trace
/// (which carries the sequence numbers of the source) is left out.
fn sensor_messages(path: &Path) -> Vec<(MessageKind, Vec<u8>)> {
    let log = FlightLog::open(path).expect("open");
    let kinds = [
        MessageKind::LidarPacket,
        MessageKind::RawImu,
        MessageKind::RawEncoder,
    ];
    let mut buf = MessageBuf::new(MessageKind::LidarPacket);
    let mut out = Vec::new();
    for record in log.raw_records(Some(&kinds)) {
        let record = record.expect("a readable record");
        buf.fill(record.kind, &record.data);
        out.push((record.kind, buf.bytes().to_vec()));
    }
    out
}

struct Packet {
    time_ns: u64,
    points: Vec<(u64, [f32; 3], f32, u32)>,
}

fn packets(messages: &[(MessageKind, Vec<u8>)]) -> Vec<Packet> {
    messages
        .iter()
        .filter(|(k, _)| *k == MessageKind::LidarPacket)
        .map(|(_, b)| {
            let p: &LidarPacket = bytemuck::from_bytes(b);
            Packet {
                time_ns: p.time_ns,
                points: p
                    .points()
                    .iter()
                    .map(|q| {
                        (
                            p.time_ns + u64::from(q.offset_ns),
                            [q.x, q.y, q.z],
                            q.intensity,
                            q.tag,
                        )
                    })
                    .collect(),
            }
        })
        .collect()
}

fn imu(messages: &[(MessageKind, Vec<u8>)]) -> Vec<(u64, [f64; 3], [f64; 3])> {
    messages
        .iter()
        .filter(|(k, _)| *k == MessageKind::RawImu)
        .map(|(_, b)| {
            let m: &RawImu = bytemuck::from_bytes(b);
            let g = if m.accel_unit == 1 { 9.80665 } else { 1.0 };
            (m.time_ns, m.accel.map(|a| a * g), m.gyro)
        })
        .collect()
}

fn rotor(messages: &[(MessageKind, Vec<u8>)]) -> Vec<(u64, f64)> {
    messages
        .iter()
        .filter(|(k, _)| *k == MessageKind::RawEncoder)
        .map(|(_, b)| {
            let m: &RawEncoder = bytemuck::from_bytes(b);
            (
                m.time_ns,
                f64::from(m.ticks) / f64::from(m.ticks_per_rev) * std::f64::consts::TAU,
            )
        })
        .collect()
}

fn assert_same_sensors(original: &Path, imported: &Path, exact_intensity: bool) {
    let (a, b) = (sensor_messages(original), sensor_messages(imported));
    let (pa, pb) = (packets(&a), packets(&b));
    assert_eq!(pa.len(), pb.len(), "packets");
    for (i, (x, y)) in pa.iter().zip(&pb).enumerate() {
        assert_eq!(x.time_ns, y.time_ns, "packet {i} time");
        assert_eq!(x.points.len(), y.points.len(), "packet {i} points");
        for (j, (p, q)) in x.points.iter().zip(&y.points).enumerate() {
            assert_eq!((p.0, p.1, p.3), (q.0, q.1, q.3), "packet {i} point {j}");
            let intensity = if exact_intensity {
                p.2
            } else {
                p.2.round().clamp(0.0, 255.0)
            };
            assert_eq!(intensity, q.2, "packet {i} point {j} intensity");
        }
    }
    let (ia, ib) = (imu(&a), imu(&b));
    assert_eq!(ia.len(), ib.len(), "imu samples");
    for (x, y) in ia.iter().zip(&ib) {
        assert_eq!(x.0, y.0);
        for k in 0..3 {
            assert!(
                (x.1[k] - y.1[k]).abs() <= 1e-12 * x.1[k].abs().max(1.0),
                "{x:?} {y:?}"
            );
            assert_eq!(x.2[k], y.2[k]);
        }
    }
    let (ra, rb) = (rotor(&a), rotor(&b));
    assert_eq!(ra.len(), rb.len(), "encoder samples");
    for (x, y) in ra.iter().zip(&rb) {
        assert_eq!(x.0, y.0);
        assert!((x.1 - y.1).abs() < 1e-9, "rotor {x:?} {y:?}");
    }
}

#[test]
fn a_flight_goes_out_and_back_in_through_rosbags_unchanged() {
    let Some(python) = python() else { return };
    let dir = temp_dir();
    let domain = Domain::new("bags", Delivery::Realtime);
    let t = Duration::from_secs(300);
    let flight = file_in(&dir, "flight.mcap");
    let aeos = |args: &[&str]| {
        let (code, stdout, stderr) = run_aeos(&domain, args, t);
        assert_eq!(code, 0, "{args:?}\n{stdout}\n{stderr}");
        stdout
    };
    aeos(&[
        "sim",
        "record",
        "--scene",
        "road-tunnel",
        "--duration",
        "3",
        "--out",
        path_str(&flight),
    ]);
    let lio = dir.path().join("lio");
    aeos(&["lio", path_str(&flight), "--out", path_str(&lio)]);
    let bag = dir.path().join("bag");
    let exported = aeos(&["export-bag", path_str(&flight), "--out", path_str(&bag)]);
    assert!(exported.contains("/aeos/odometry"), "{exported}");

    // rosbags reads the export; its odometry is the estimate of `aeos lio`.
    let estimate = lio.join("estimate.tum");
    let said = run_python(
        &python,
        &[
            SCRIPT,
            "odometry",
            path_str(&bag),
            "/aeos/odometry",
            path_str(&estimate),
        ],
    );
    assert!(said.contains("largest stamp difference 0 ns"), "{said}");

    // evo reads it too.
    let evo_tum = evo_bag_to_tum(&python, &bag, "/aeos/odometry", &dir.path().join("evo"));
    assert_same_tum(&evo_tum, &estimate, 1e-9);

    // rosbags writes the sensors again, both LiDAR message types; they import unchanged.
    let (pc2, custom) = (dir.path().join("pc2"), dir.path().join("custom"));
    run_python(
        &python,
        &[
            SCRIPT,
            "rewrite",
            path_str(&bag),
            path_str(&pc2),
            path_str(&custom),
        ],
    );
    for (name, source, exact_intensity) in [("pc2", &pc2, true), ("custom", &custom, false)] {
        let imported = file_in(&dir, &format!("{name}.mcap"));
        let report = aeos(&["import-bag", path_str(source), "--out", path_str(&imported)]);
        assert!(report.contains("/rotor/joint_states"), "{report}");
        assert!(!report.contains("skipped"), "{report}");
        assert_same_sensors(&flight, &imported, exact_intensity);
        // The estimate on the imported flight is the original's.
        let out = dir.path().join(format!("lio-{name}"));
        aeos(&["lio", path_str(&imported), "--out", path_str(&out)]);
        assert_same_tum(&out.join("estimate.tum"), &estimate, 0.0);
    }

    // A TUM file as the truth in place of the bag's topic, interleaved with the sensors.
    let truth = lio.join("groundtruth.tum");
    let with_tum = file_in(&dir, "with-tum.mcap");
    let report = aeos(&[
        "import-bag",
        path_str(&pc2),
        "--truth-tum",
        path_str(&truth),
        "--out",
        path_str(&with_tum),
    ]);
    assert!(report.contains("truth  (--truth-tum)"), "{report}");
    let out = dir.path().join("lio-tum");
    aeos(&["lio", path_str(&with_tum), "--out", path_str(&out)]);
    assert_same_tum(&out.join("groundtruth.tum"), &truth, 1e-12);
    assert_same_tum(&out.join("estimate.tum"), &estimate, 0.0);
}

/// Two TUM files with the same stamps and poses equal to `tolerance`.
fn assert_same_tum(a: &Path, b: &Path, tolerance: f64) {
    let read = |p: &Path| -> Vec<Vec<f64>> {
        std::fs::read_to_string(p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .map(|l| {
                l.split_whitespace()
                    .map(|v| v.parse().expect("a number"))
                    .collect()
            })
            .collect()
    };
    let (x, y) = (read(a), read(b));
    assert_eq!(x.len(), y.len(), "{} and {}", a.display(), b.display());
    for (r, s) in x.iter().zip(&y) {
        assert!((r[0] - s[0]).abs() < 1e-6, "stamps {r:?} {s:?}");
        for k in 1..8 {
            assert!(
                (r[k] - s[k]).abs() <= tolerance,
                "{} vs {}: {r:?} {s:?}",
                a.display(),
                b.display()
            );
        }
    }
}

#[test]
fn a_real_bag_written_by_other_tools_gives_the_odometry_evo_reads() {
    let Some(python) = python() else { return };
    if !Path::new(TURTLEBOT).is_file() {
        eprintln!("SKIPPED: {TURTLEBOT} is absent (the shared real-data directory)");
        return;
    }
    let dir = temp_dir();
    let domain = Domain::new("bagtum", Delivery::Realtime);
    let ours = file_in(&dir, "odom.tum");
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &["bag-tum", TURTLEBOT, "/odom", "--out", path_str(&ours)],
        Duration::from_secs(60),
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("2639 poses"), "{stdout}");
    let evo_tum = evo_bag_to_tum(
        &python,
        Path::new(TURTLEBOT),
        "/odom",
        &dir.path().join("evo"),
    );
    assert_same_tum(&ours, &evo_tum, 0.0);
}

#[test]
fn a_bag_without_a_rotor_imports_as_a_fixed_lidar_and_flies_end_to_end() {
    let Some(python) = python() else { return };
    let dir = temp_dir();
    let domain = Domain::new("bagfixed", Delivery::Realtime);
    let t = Duration::from_secs(300);
    let aeos = |args: &[&str]| {
        let (code, stdout, stderr) = run_aeos(&domain, args, t);
        assert_eq!(code, 0, "{args:?}\n{stdout}\n{stderr}");
        stdout
    };
    let flight = file_in(&dir, "flight.mcap");
    aeos(&[
        "sim",
        "record",
        "--scene",
        "building",
        "--policy",
        "still",
        "--duration",
        "4",
        "--out",
        path_str(&flight),
    ]);
    let bag = dir.path().join("bag");
    aeos(&["export-bag", path_str(&flight), "--out", path_str(&bag)]);
    let fixed = dir.path().join("fixed");
    run_python(
        &python,
        &[
            SCRIPT,
            "drop",
            path_str(&bag),
            "/rotor/joint_states",
            path_str(&fixed),
        ],
    );
    let imported = file_in(&dir, "fixed.mcap");
    let report = aeos(&["import-bag", path_str(&fixed), "--out", path_str(&imported)]);
    assert!(report.contains("none: a fixed LiDAR"), "{report}");
    let out = dir.path().join("lio");
    aeos(&["lio", path_str(&imported), "--out", path_str(&out)]);
    // A short flight is nearly straight (no SE(3) alignment exists), and the estimate starts
    // at the origin: compare each pose's displacement from the first.
    let positions = |p: &Path| -> Vec<[f64; 3]> {
        std::fs::read_to_string(p)
            .expect("a TUM file")
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| {
                let v: Vec<f64> = l
                    .split_whitespace()
                    .map(|x| x.parse().expect("a number"))
                    .collect();
                [v[1], v[2], v[3]]
            })
            .collect()
    };
    let (estimate, truth) = (
        positions(&out.join("estimate.tum")),
        positions(&out.join("groundtruth.tum")),
    );
    assert_eq!(estimate.len(), truth.len());
    assert!(estimate.len() >= 35, "{} poses", estimate.len());
    let worst = estimate
        .iter()
        .zip(&truth)
        .map(|(e, g)| {
            (0..3)
                .map(|k| ((e[k] - estimate[0][k]) - (g[k] - truth[0][k])).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    let flown = (0..3)
        .map(|k| (truth[truth.len() - 1][k] - truth[0][k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(flown > 1.0, "flew {flown} m");
    assert!(
        worst < 0.05,
        "displacement error {worst} m over {flown} m on the fixed-LiDAR import"
    );
}
