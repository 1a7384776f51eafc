//! One recorded flight through the process pipeline (replay -> ingest -> lio -> recorder,
//! lossless) and through the lockstep cores gives the same odometry bit for bit, apart from
//! the stages' wall-clock stamps.

mod common;

use std::time::Duration;

use aeos_bus::Delivery;
use aeos_ingest::IngestConfig;
use aeos_lio::odometry::LioConfig;
use aeos_pipeline::OdometryChain;
use aeos_replay::{FlightLog, MessageBuf, TimeOrdered};
use aeos_types::{LidarPacket, MessageKind, Odometry, RawEncoder, RawImu, Trace};
use common::*;

fn without_stamps(mut odometry: Odometry) -> Odometry {
    odometry.trace.stamps_ns = [0; aeos_types::STAGE_COUNT];
    odometry
}

fn lockstep_odometry(log: &FlightLog) -> Vec<Odometry> {
    let mut chain =
        OdometryChain::new(IngestConfig::default(), LioConfig::default()).expect("defaults");
    let mut buf = MessageBuf::new(MessageKind::LidarPacket);
    let mut out = Vec::new();
    let kinds = [
        MessageKind::LidarPacket,
        MessageKind::RawImu,
        MessageKind::RawEncoder,
    ];
    let mut on_scan = |o: aeos_pipeline::OdometryOutput<'_>| {
        if let Ok((_, odometry, _)) = o.result {
            out.push(without_stamps(*odometry));
        }
    };
    for record in TimeOrdered::new(log.raw_records(Some(&kinds)), 1_000_000_000) {
        let record = record.expect("a clean log");
        assert!(buf.fill(record.kind, &record.data));
        match record.kind {
            MessageKind::RawImu => {
                chain
                    .push_raw_imu(buf.view::<RawImu>().expect("imu"))
                    .expect("imu");
            }
            MessageKind::RawEncoder => {
                chain
                    .push_raw_encoder(buf.view::<RawEncoder>().expect("encoder"))
                    .expect("encoder");
            }
            MessageKind::LidarPacket => chain
                .push_packet(
                    buf.view::<LidarPacket>().expect("packet"),
                    &aeos_types::NoClock,
                    &mut on_scan,
                )
                .expect("packet"),
            _ => {}
        }
    }
    chain.finish(&aeos_types::NoClock, &mut on_scan);
    out
}

#[test]
fn process_pipeline_and_lockstep_give_the_same_odometry() {
    let dir = temp_dir();
    let flight = file_in(&dir, "flight.mcap");
    let recorded = file_in(&dir, "odometry.mcap");
    let domain = Domain::new("parity", Delivery::Lossless);
    let t = Duration::from_secs(300);
    record_building_flight(&domain, 6, &flight);
    let expected = lockstep_odometry(&FlightLog::open(&flight).expect("open flight"));
    assert!(expected.len() >= 55, "{} odometry messages", expected.len());

    let mut status = StatusWatch::new(&domain);
    let mut ingest = domain.spawn(&["service", "ingest"]);
    let mut lio = domain.spawn(&["service", "lio"]);
    let mut recorder = domain.spawn(&[
        "record",
        "--out",
        path_str(&recorded),
        "--topics",
        "lio/odometry",
    ]);
    wait_until("ingest, lio and the recorder report", t, || {
        let up = status.poll();
        ["ingest", "lio", "record"]
            .iter()
            .all(|name| up.contains_key(*name))
    });
    let (code, replay_out, stderr) = run_aeos(
        &domain,
        &[
            "replay",
            path_str(&flight),
            "--max",
            "--wait-subscribers",
            "1",
            "--topics",
            "sensor/lidar,sensor/imu,sensor/encoder",
        ],
        t,
    );
    assert_eq!(code, 0, "replay failed:\n{replay_out}\n{stderr}");
    ingest.signal(libc::SIGTERM);
    assert!(ingest.wait(t).success(), "{}", ingest.stderr_text());
    status.wait_for_input("record", expected.len() as u64, t);
    lio.signal(libc::SIGTERM);
    assert!(lio.wait(t).success(), "{}", lio.stderr_text());
    recorder.signal(libc::SIGINT);
    assert!(recorder.wait(t).success(), "{}", recorder.stderr_text());
    drop(status);

    let log = FlightLog::open(&recorded).expect("open recording");
    let mut got = Vec::new();
    for record in log.raw_records(Some(&[MessageKind::Odometry])) {
        let record = record.expect("a clean recording");
        let mut buf = MessageBuf::new(MessageKind::Odometry);
        assert!(buf.fill(record.kind, &record.data));
        let odometry = *buf.view::<Odometry>().expect("odometry");
        assert!(Trace::stamp_of(&odometry.trace, aeos_types::Stage::Lio).is_some());
        got.push(without_stamps(odometry));
    }
    assert_eq!(got.len(), expected.len(), "odometry message count");
    for (i, (a, b)) in expected.iter().zip(&got).enumerate() {
        assert_eq!(
            bytemuck::bytes_of(a),
            bytemuck::bytes_of(b),
            "odometry {i} differs: lockstep {:?} vs process {:?}",
            a.position,
            b.position
        );
    }
    let left = aeos_bus::Bus::close_domain(&domain.config).expect("close");
    assert!(left.is_empty(), "shared memory left: {left:?}");
}
