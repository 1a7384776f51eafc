//! aeos-mavlink's link, heard by pymavlink: a known motion (forward, left and up, a 90
//! degree left yaw, then a LIO restart) goes out as ODOMETRY over UDP to
//! `receive_odometry.py`, which stands in for the autopilot (answers TIMESYNC with a clock
//! 5 s ahead, sends an autopilot's HEARTBEAT) and prints what it decoded.
//!
//! Needs `AEOS_PYTHON`, a Python with scripts/requirements-check.txt installed (pymavlink).

use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use aeos_lio::wire::status;
use aeos_mavlink::{AutopilotState, MavlinkLink, MavlinkServiceConfig, TimeBase};
use aeos_types::{monotonic_ns, Odometry, Stage};
use bytemuck::Zeroable;
use serde_json::Value;

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/receive_odometry.py");
/// The stand-in autopilot's clock runs this far ahead of ours.
const OFFSET_NS: i64 = 5_000_000_000;
const MAX_RTT_MS: u64 = 50;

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

fn free_udp_port() -> u16 {
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind a free port");
    socket.local_addr().expect("local address").port()
}

/// One estimate: time s, position, yaw (rad, about z up), world velocity, status, mask.
fn estimate(
    time_s: f64,
    position: [f64; 3],
    yaw: f64,
    velocity: [f64; 3],
    lio_status: u32,
    degenerate_mask: u32,
) -> Odometry {
    let mut o = Odometry::zeroed();
    o.time_ns = (time_s * 1e9) as u64;
    o.position = position;
    o.orientation = [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()];
    o.velocity = velocity;
    o.status = lio_status;
    o.degenerate_mask = degenerate_mask;
    // (rot x, rot y, rot z, pos x, pos y, pos z) variances, and pos x with pos y.
    for (i, v) in [0.001, 0.002, 0.003, 0.1, 0.2, 0.3].iter().enumerate() {
        o.covariance[i * 7] = *v;
    }
    o.covariance[3 * 6 + 4] = 0.05;
    o.covariance[4 * 6 + 3] = 0.05;
    o.trace.stamp(Stage::Source, monotonic_ns());
    o
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() < 1e-5, "{what}: {a} != {b}");
}

#[test]
fn pymavlink_decodes_our_odometry_in_px4s_frames() {
    let Some(python) = python() else { return };
    let port = free_udp_port();
    let mut child = Command::new(&python)
        .args([SCRIPT, &port.to_string(), "4", &OFFSET_NS.to_string(), "30"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start python");
    let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
    let mut ready = String::new();
    stdout.read_line(&mut ready).expect("read READY");
    assert_eq!(ready.trim(), "READY", "the script did not start");

    let config = MavlinkServiceConfig {
        address: format!("udpout:127.0.0.1:{port}"),
        time_base: TimeBase::Autopilot,
        timesync_period_ms: 20,
        timesync_max_rtt_ms: MAX_RTT_MS,
        ..Default::default()
    };
    let mut link = MavlinkLink::open(config).expect("open the link");
    // Heartbeat and TIMESYNC go out; wait (bounded) for the answers to come back.
    for _ in 0..1500 {
        link.poll().expect("poll");
        if link.autopilot_offset_ns().is_some()
            && matches!(link.autopilot(), AutopilotState::Seen { .. })
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let offset = link
        .autopilot_offset_ns()
        .expect("no TIMESYNC answer was used");
    let rtt_bound_ns = (MAX_RTT_MS * 1_000_000 / 2) as i64;
    assert!(
        (offset - OFFSET_NS).abs() <= rtt_bound_ns,
        "offset {offset} ns, expected {OFFSET_NS} within half the largest round trip"
    );
    assert_eq!(link.autopilot(), AutopilotState::Seen { component_id: 1 });

    let yaw90 = std::f64::consts::FRAC_PI_2;
    let motion = [
        // Forward along the world's x at 2 m/s, yaw 0.
        estimate(
            1.0,
            [1.0, 0.0, 0.0],
            0.0,
            [2.0, 0.0, 0.0],
            status::CONVERGED,
            0,
        ),
        // Then left (+y) and up (+z), as the velocity predicts; position x degenerate.
        estimate(
            1.5,
            [2.0, 0.5, 0.25],
            0.0,
            [0.0, 1.5, 0.2],
            status::CONVERGED,
            0b1000,
        ),
        // Yawed 90 degrees left, still moving along the world's +y: forward in the body.
        estimate(
            2.0,
            [2.0, 1.25, 0.35],
            yaw90,
            [0.0, 1.5, 0.2],
            status::NOT_CONVERGED,
            0,
        ),
        // The LIO restarts: a new map at the origin.
        estimate(
            2.1,
            [0.0, 0.0, 0.0],
            0.0,
            [0.0, 0.0, 0.0],
            status::MAP_STARTED,
            0,
        ),
    ];
    for odometry in &motion {
        link.send_odometry(odometry).expect("send odometry");
    }
    let mut rest = String::new();
    stdout
        .read_to_string(&mut rest)
        .expect("read the script's output");
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        e.read_to_string(&mut stderr).expect("read stderr");
    }
    let exit = child.wait().expect("wait for python");
    assert!(
        exit.success(),
        "receive_odometry.py failed: {stderr}\n{rest}"
    );

    let messages: Vec<Value> = rest
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let of = |kind: &str| -> Vec<&Value> {
        messages
            .iter()
            .filter(|m| m["mavpackettype"] == kind)
            .collect()
    };
    let heartbeats = of("HEARTBEAT");
    assert!(!heartbeats.is_empty(), "no heartbeat arrived");
    let hb = heartbeats[0];
    assert_eq!(hb["type"], 18, "MAV_TYPE_ONBOARD_CONTROLLER");
    assert_eq!(hb["autopilot"], 8, "MAV_AUTOPILOT_INVALID");
    assert_eq!(
        (hb["src_system"].as_u64(), hb["src_component"].as_u64()),
        (Some(1), Some(197))
    );
    assert!(of("DONE")[0]["timesync_answered"].as_u64().unwrap_or(0) >= 1);

    let odometry = of("ODOMETRY");
    assert_eq!(odometry.len(), 4);
    for (m, sent) in odometry.iter().zip(&motion) {
        assert_eq!(m["mavlink2"], true);
        assert_eq!(m["frame_id"], 20, "MAV_FRAME_LOCAL_FRD");
        assert_eq!(m["child_frame_id"], 12, "MAV_FRAME_BODY_FRD");
        assert_eq!(m["estimator_type"], 3, "MAV_ESTIMATOR_TYPE_VIO");
        // Stamped in the autopilot's clock: the source stamp plus the measured offset.
        let source = sent.trace.stamp_of(Stage::Source).expect("source stamp") as i64;
        let error_ns = m["time_usec"].as_i64().expect("time_usec") * 1000 - (source + OFFSET_NS);
        assert!(
            error_ns.abs() <= rtt_bound_ns + 1000,
            "time_usec off by {error_ns} ns"
        );
        // Covariance: x, y, z, roll, pitch, yaw on the diagonal; x with y flipped.
        let cov = m["pose_covariance"].as_array().expect("pose_covariance");
        let c = |i: usize| cov[i].as_f64().expect("covariance entry");
        for (i, v) in [
            (0, 0.1),
            (6, 0.2),
            (11, 0.3),
            (15, 0.001),
            (18, 0.002),
            (20, 0.003),
        ] {
            close(c(i), v, &format!("pose_covariance[{i}]"));
        }
        close(c(1), -0.05, "cov(x, y)");
        assert!(
            m["velocity_covariance"][0].is_null(),
            "velocity covariance is unknown (NaN)"
        );
        assert!(m["rollspeed"].is_null() && m["yawspeed"].is_null());
    }
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let expect = [
        // x, y, z, q (w x y z), vx, vy, vz, reset_counter, quality
        (
            [1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            0,
            100,
        ),
        (
            [2.0, -0.5, -0.25],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, -1.5, -0.2],
            0,
            85,
        ),
        (
            [2.0, -1.25, -0.35],
            [h, 0.0, 0.0, -h],
            [1.5, 0.0, -0.2],
            0,
            50,
        ),
        (
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            1,
            100,
        ),
    ];
    for (i, (m, (p, q, v, reset, quality))) in odometry.iter().zip(expect).enumerate() {
        for (key, value) in ["x", "y", "z"].iter().zip(p) {
            close(f(m, key), value, &format!("odometry {i} {key}"));
        }
        let got_q = m["q"].as_array().expect("q");
        for (k, value) in q.iter().enumerate() {
            close(
                got_q[k].as_f64().expect("q entry"),
                *value,
                &format!("odometry {i} q[{k}]"),
            );
        }
        for (key, value) in ["vx", "vy", "vz"].iter().zip(v) {
            close(f(m, key), value, &format!("odometry {i} {key}"));
        }
        assert_eq!(m["reset_counter"], reset, "odometry {i} reset_counter");
        assert_eq!(m["quality"], quality, "odometry {i} quality");
    }
}
