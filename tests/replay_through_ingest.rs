//! (a) A generated flight replayed through the ingest process into the recorder comes back
//! complete, in order and byte-identical; ingest's output equals the lockstep core's.

mod common;

use std::collections::BTreeMap;

use aeos_bus::Delivery;
use aeos_ingest::{Ingest, IngestConfig};
use aeos_replay::synthetic::{write_synthetic_log, SyntheticFlight};
use aeos_replay::{FlightLog, MessageBuf, RawRecord};
use aeos_types::{
    Encoder, Imu, LidarPacket, LidarScan, Message, MessageKind, RawEncoder, RawImu, Stage, Trace,
};
use common::*;

/// What the ingest core gives for the log in lockstep, one process, no bus: per topic the
/// messages' bytes cut at their used length; and how many scans only `finish` releases.
fn lockstep_ingest(records: &[RawRecord]) -> (BTreeMap<&'static str, Vec<Vec<u8>>>, usize) {
    let mut ingest = Ingest::new(IngestConfig::default()).expect("default config");
    let mut out: BTreeMap<&'static str, Vec<Vec<u8>>> = BTreeMap::new();
    let mut buf = MessageBuf::new(MessageKind::LidarPacket);
    let mut imu = MessageBuf::new(MessageKind::Imu);
    let mut encoder = MessageBuf::new(MessageKind::Encoder);
    let mut scan = MessageBuf::new(MessageKind::LidarScan);
    let mut take_scans = |ingest: &mut Ingest, out: &mut BTreeMap<_, Vec<Vec<u8>>>| {
        let mut taken = 0;
        loop {
            scan.fill(MessageKind::LidarScan, &[]);
            if !ingest.take_scan(scan.view_mut::<LidarScan>().expect("scan")) {
                return taken;
            }
            out.entry(LidarScan::TOPIC)
                .or_default()
                .push(scan.bytes()[..scan.used_len()].to_vec());
            taken += 1;
        }
    };
    for record in records {
        assert!(buf.fill(record.kind, &record.data));
        match record.kind {
            MessageKind::RawImu => {
                imu.fill(MessageKind::Imu, &[]);
                ingest
                    .push_imu(
                        buf.view::<RawImu>().expect("imu"),
                        imu.view_mut::<Imu>().expect("imu"),
                    )
                    .expect("valid imu");
                out.entry(Imu::TOPIC)
                    .or_default()
                    .push(imu.bytes().to_vec());
            }
            MessageKind::RawEncoder => {
                encoder.fill(MessageKind::Encoder, &[]);
                ingest
                    .push_encoder(
                        buf.view::<RawEncoder>().expect("encoder"),
                        encoder.view_mut::<Encoder>().expect("encoder"),
                    )
                    .expect("valid encoder");
                out.entry(Encoder::TOPIC)
                    .or_default()
                    .push(encoder.bytes().to_vec());
            }
            MessageKind::LidarPacket => {
                ingest
                    .push_packet(buf.view::<LidarPacket>().expect("packet"))
                    .expect("valid packet");
                take_scans(&mut ingest, &mut out);
            }
            other => panic!("unexpected {other:?} in a sensor log"),
        }
    }
    ingest.finish();
    let released_by_finish = take_scans(&mut ingest, &mut out);
    (out, released_by_finish)
}

/// The bytes with the ingest stage's stamp (a wall-clock time) cleared.
fn without_ingest_stamp(bytes: &[u8]) -> Vec<u8> {
    let mut bytes = bytes.to_vec();
    let at = core::mem::offset_of!(Trace, stamps_ns) + 8 * Stage::Ingest as usize;
    bytes[at..at + 8].fill(0);
    bytes
}

fn by_topic(log: &FlightLog) -> BTreeMap<String, Vec<RawRecord>> {
    let mut topics: BTreeMap<String, Vec<RawRecord>> = BTreeMap::new();
    for record in log.raw_records(None) {
        let record = record.expect("a clean log");
        topics
            .entry(record.kind.topic().to_string())
            .or_default()
            .push(record);
    }
    topics
}

#[test]
fn replay_through_ingest_into_the_recorder_loses_nothing_and_changes_nothing() {
    let dir = temp_dir();
    let generated = file_in(&dir, "generated.mcap");
    let recorded = file_in(&dir, "recorded.mcap");
    let flight = SyntheticFlight {
        duration_s: 3.0,
        ..SyntheticFlight::default()
    };
    let counts = write_synthetic_log(&generated, &flight).expect("generate");
    let source = FlightLog::open(&generated).expect("open generated");
    let source_records: Vec<RawRecord> = source
        .raw_records(None)
        .collect::<Result<_, _>>()
        .expect("a clean generated log");
    let (expected, released_by_finish) = lockstep_ingest(&source_records);
    let sensor_count = source_records.len() as u64;
    let outputs: u64 = expected.values().map(|v| v.len() as u64).sum();
    assert_eq!(sensor_count, counts.packets + counts.imu + counts.encoder);

    let domain = Domain::new("a", Delivery::Lossless);
    let before_finish = sensor_count + outputs - released_by_finish as u64;
    let (recorder_out, replay_out) = replay_through_ingest_into_recorder(
        &domain,
        &generated,
        &recorded,
        "sensor/lidar,sensor/imu,sensor/encoder,lidar/scan,imu,encoder",
        2,
        (before_finish, sensor_count + outputs),
    );
    assert!(
        replay_out.contains(&format!("published {sensor_count} messages")),
        "{replay_out}"
    );
    assert!(
        recorder_out.contains("(0 sequence gap(s))"),
        "{recorder_out}"
    );

    let log = FlightLog::open(&recorded).expect("open recording");
    let got = by_topic(&log);
    let mut source_by_topic: BTreeMap<String, Vec<&RawRecord>> = BTreeMap::new();
    for r in &source_records {
        source_by_topic
            .entry(r.kind.topic().to_string())
            .or_default()
            .push(r);
    }
    for (topic, sent) in &source_by_topic {
        let back = &got[topic];
        assert_eq!(back.len(), sent.len(), "{topic}: message count");
        for (i, (a, b)) in sent.iter().zip(back).enumerate() {
            assert_eq!(a.data, b.data, "{topic} message {i} differs");
            assert_eq!(a.log_time_ns, b.log_time_ns, "{topic} message {i} log time");
        }
    }
    for (topic, want) in &expected {
        let back = &got[*topic];
        assert_eq!(back.len(), want.len(), "{topic}: message count");
        for (i, (w, b)) in want.iter().zip(back).enumerate() {
            assert_eq!(
                without_ingest_stamp(w),
                without_ingest_stamp(&b.data),
                "{topic} message {i} differs from the lockstep core's"
            );
            assert!(Trace::stamp_of(
                &MessageKind::trace_of(&b.data).expect("trace"),
                Stage::Ingest
            )
            .is_some());
        }
    }
    let scans = &got[LidarScan::TOPIC];
    assert_eq!(scans.len(), 30, "3 s at 10 Hz");
    assert!(scans
        .windows(2)
        .all(|w| MessageKind::trace_of(&w[1].data).unwrap().seq
            == MessageKind::trace_of(&w[0].data).unwrap().seq + 1));
    let left = aeos_bus::Bus::close_domain(&domain.config).expect("close");
    assert!(left.is_empty(), "shared memory left: {left:?}");
}
