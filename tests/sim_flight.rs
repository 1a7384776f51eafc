//! The simulator's two ways to run, end to end: `aeos sim record` writes a flight that
//! replays through ingest, and `aeos service sim` publishes in real time and obeys
//! `control/motor`.

mod common;

use std::f64::consts::TAU;
use std::time::{Duration, Instant};

use aeos_bus::Delivery;
use aeos_replay::{FlightLog, MessageBuf};
use aeos_types::{GroundTruth, LidarScan, MessageKind, MotorCommand};
use common::*;

const T: Duration = Duration::from_secs(120);

#[test]
fn a_recorded_simulated_flight_replays_through_ingest_with_the_true_rotor_angles() {
    let dir = temp_dir();
    let flight = file_in(&dir, "flight.mcap");
    let scans = file_in(&dir, "scans.mcap");
    let domain = Domain::new("simrec", Delivery::Lossless);
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &[
            "sim",
            "record",
            "--scene",
            "road-tunnel",
            "--policy",
            "fixed-fast",
            "--duration",
            "3",
            "--out",
            path_str(&flight),
        ],
        T,
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let summary = FlightLog::open(&flight).expect("open").summary();
    assert!(summary.errors.is_empty(), "{:?}", summary.errors);
    let count = |topic: &str| summary.topics.get(topic).map(|t| t.messages).unwrap_or(0);
    // 3 s at 200 Hz and 400 Hz, both ends included (a frame carries the sample at its end).
    assert_eq!(count("sensor/imu"), 601);
    assert_eq!(count("sensor/encoder"), 1201);
    assert_eq!(count("sensor/lidar"), 300);
    assert_eq!(count("sim/ground_truth"), 30);

    replay_through_ingest_into_recorder(
        &domain,
        &flight,
        &scans,
        "lidar/scan",
        1,
        // 30 scans; the last is released when ingest stops.
        (29, 30),
    );
    // Each scan's last point carries the rotor angle of the scan's end: compare with truth.
    let truths: Vec<GroundTruth> = FlightLog::open(&flight)
        .expect("open")
        .raw_records(Some(&[MessageKind::GroundTruth]))
        .map(|r| {
            let mut buf = MessageBuf::new(MessageKind::GroundTruth);
            buf.fill(MessageKind::GroundTruth, &r.expect("clean").data);
            *buf.view::<GroundTruth>().expect("truth")
        })
        .collect();
    let log = FlightLog::open(&scans).expect("open scans");
    let mut compared = 0;
    for record in log.raw_records(Some(&[MessageKind::LidarScan])) {
        let mut buf = MessageBuf::new(MessageKind::LidarScan);
        buf.fill(MessageKind::LidarScan, &record.expect("clean").data);
        let scan = buf.view::<LidarScan>().expect("scan");
        let Some(truth) = truths.iter().find(|t| t.time_ns == scan.end_time_ns) else {
            continue;
        };
        let Some(last) = scan.points().last() else {
            continue;
        };
        let point_time = scan.start_time_ns + last.offset_ns as u64;
        let expected = (truth.rotor_angle
            - truth.rotor_speed * (scan.end_time_ns - point_time) as f64 * 1e-9)
            .rem_euclid(TAU);
        let error =
            ((last.rotor_angle as f64 - expected + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0).abs();
        assert!(
            error < 3e-3,
            "scan {}: rotor angle {} vs truth {expected}",
            scan.trace.seq,
            last.rotor_angle
        );
        compared += 1;
    }
    assert!(compared >= 25, "compared {compared} scans with the truth");
}

#[test]
fn the_sim_service_publishes_in_real_time_and_turns_the_rotor_as_commanded() {
    let domain = Domain::new("simsvc", Delivery::Realtime);
    let bus = domain.bus("test_commander");
    let truth = bus.subscriber::<GroundTruth>().expect("truth");
    let mut motor = bus.publisher::<MotorCommand>().expect("motor");
    let mut sim = domain.spawn(&["service", "sim"]);
    let started = Instant::now();
    let mut seen = Vec::new();
    while started.elapsed() < Duration::from_secs(30) && seen.len() < 25 {
        let mut command = motor.loan_zeroed().expect("loan");
        command.angular_velocity = -3.0;
        command.send().expect("send");
        truth
            .drain(|t| seen.push((t.time_ns, t.rotor_speed)))
            .expect("drain");
        std::thread::sleep(Duration::from_millis(20));
    }
    sim.signal(libc::SIGTERM);
    assert!(sim.wait(T).success(), "{}", sim.stderr_text());
    assert!(seen.len() >= 25, "ground truth messages: {}", seen.len());
    // The rotor starts at 8 rad/s and follows the -3 rad/s command within the 40 rad/s^2
    // acceleration limit: 11 rad/s of change takes 0.275 s plus the command delay.
    let (_, last_speed) = seen[seen.len() - 1];
    assert!((last_speed + 3.0).abs() < 1e-6, "rotor speed {last_speed}");
    // Real time: 0.1 s of sensor time per 0.1 s of wall time, give or take scheduling.
    let span_s = (seen[seen.len() - 1].0 - seen[0].0) as f64 * 1e-9;
    assert!(span_s > 1.5, "{span_s}");
}
