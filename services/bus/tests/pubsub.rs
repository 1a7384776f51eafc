mod common;

use std::time::Duration;

use aeos_bus::{Bus, BusConfig, Delivery, Wake};
use aeos_types::{LidarScan, Message, RawImu, ScanPoint, Stage};
use common::DomainGuard;

fn config(test: &str, delivery: Delivery) -> BusConfig {
    BusConfig {
        domain: format!("t{}_{test}", std::process::id()),
        delivery,
        max_block: Duration::from_millis(50),
        iceoryx2_config: None,
        ..BusConfig::default()
    }
}

#[test]
fn a_full_scan_goes_through_shared_memory_and_wakes_the_waiter() {
    let config = config("scan", Delivery::Realtime);
    {
        let bus = Bus::open(config.clone(), "scan_test").expect("bus");
        let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
        let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
        let waiter = bus.waiter().expect("waiter");
        let _attached = waiter.attach(&subscriber).expect("attach");
        assert_eq!(publisher.subscriber_count(), 1);
        assert_eq!(subscriber.publisher_count(), 1);

        assert_eq!(
            waiter.wait(Duration::from_millis(10)).expect("wait"),
            Wake::Timeout
        );

        let mut loan = publisher.loan_zeroed().expect("loan");
        assert!(loan.as_bytes().iter().all(|&b| b == 0));
        loan.trace.seq = 7;
        loan.trace.stamp(Stage::Ingest, 123);
        loan.len = 24_000;
        loan.points[23_999] = ScanPoint {
            x: 1.0,
            y: 2.0,
            z: 3.0,
            intensity: 4.0,
            offset_ns: 5,
            rotor_angle: 6.0,
        };
        assert_eq!(loan.send().expect("send"), 1);

        assert_eq!(
            waiter.wait(Duration::from_secs(5)).expect("wait"),
            Wake::Events
        );
        let mut seen = 0;
        subscriber
            .drain(|scan| {
                seen += 1;
                assert_eq!(scan.trace.seq, 7);
                assert_eq!(scan.trace.stamp_of(Stage::Ingest), Some(123));
                assert_eq!(scan.points()[23_999].rotor_angle, 6.0);
                assert_eq!(scan.used_len(), core::mem::size_of::<LidarScan>());
            })
            .expect("drain");
        assert_eq!(seen, 1);
        // The wake-up was consumed: nothing new, so the next wait times out.
        assert_eq!(
            waiter.wait(Duration::from_millis(10)).expect("wait"),
            Wake::Timeout
        );
        assert_eq!(publisher.stats().sent, 1);
    }
    let left = Bus::close_domain(&config).expect("close");
    assert!(left.is_empty(), "left behind: {left:?}");
}

fn imu(seq: u64) -> RawImu {
    let mut m: RawImu = bytemuck::Zeroable::zeroed();
    m.trace.seq = seq;
    m.time_ns = seq * 5_000_000;
    m
}

/// A side subscriber reads every message but takes no wake-ups: a waiter refuses it by
/// name, and a waker's waits are not cut short by its topic.
#[test]
fn a_side_subscriber_reads_without_wake_ups() {
    let domain = DomainGuard(config("side", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "side_test").expect("bus");
    let mut publisher = bus.publisher::<RawImu>().expect("publisher");
    let side = bus.side_subscriber::<RawImu>().expect("side subscriber");
    let waiter = bus.waiter().expect("waiter");
    let refused = waiter
        .attach(&side)
        .err()
        .expect("a side subscriber is refused");
    assert!(refused.to_string().contains(RawImu::TOPIC), "{refused}");
    let waking = bus.subscriber::<LidarScan>().expect("subscriber");
    let _attached = waiter.attach(&waking).expect("attach");
    for seq in 0..3 {
        let mut loan = publisher.loan_zeroed().expect("loan");
        *loan = imu(seq);
        assert_eq!(loan.send().expect("send"), 1);
    }
    assert_eq!(
        waiter.wait(Duration::from_millis(10)).expect("wait"),
        Wake::Timeout
    );
    let mut seqs = Vec::new();
    side.drain(|m| seqs.push(m.trace.seq)).expect("drain");
    assert_eq!(seqs, [0, 1, 2]);
}

#[test]
fn gaps_and_restarts_in_the_sequence_are_counted() {
    let domain = DomainGuard(config("gaps", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "gaps_test").expect("bus");
    let mut publisher = bus.publisher::<RawImu>().expect("publisher");
    let subscriber = bus.subscriber::<RawImu>().expect("subscriber");
    for seq in [0, 1, 2, 5, 6, 0, 1] {
        publisher.publish_copy(&imu(seq)).expect("send");
    }
    let mut seqs = Vec::new();
    subscriber.drain(|m| seqs.push(m.trace.seq)).expect("drain");
    assert_eq!(seqs, [0, 1, 2, 5, 6, 0, 1]);
    let stats = subscriber.stats();
    assert_eq!((stats.received, stats.gaps, stats.resets), (7, 2, 1));
}

#[test]
fn realtime_drops_when_a_subscriber_is_full_and_counts_it() {
    let domain = DomainGuard(config("drop", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "drop_test").expect("bus");
    let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
    let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
    let total = LidarScan::SUBSCRIBER_BUFFER as u64 + 3;
    for seq in 0..total {
        let mut loan = publisher.loan_zeroed().expect("loan");
        loan.trace.seq = seq;
        loan.send().expect("send");
    }
    assert_eq!(publisher.stats().dropped, 3);
    let mut seqs = Vec::new();
    subscriber.drain(|m| seqs.push(m.trace.seq)).expect("drain");
    // The oldest are kept; the newest that found the buffer full were dropped and counted.
    assert_eq!(
        seqs,
        (0..LidarScan::SUBSCRIBER_BUFFER as u64).collect::<Vec<_>>()
    );
}

#[test]
fn lossless_waits_for_room_then_gives_up_on_a_stuck_subscriber() {
    let domain = DomainGuard(config("lossless", Delivery::Lossless));
    let bus = Bus::open(domain.0.clone(), "lossless_test").expect("bus");
    let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
    let _stuck = bus.subscriber::<LidarScan>().expect("subscriber");
    for _ in 0..LidarScan::SUBSCRIBER_BUFFER + 1 {
        publisher.loan_zeroed().expect("loan").send().expect("send");
    }
    // The subscriber never reads: the last send waited max_block (50 ms) and then dropped.
    assert_eq!(publisher.stats().dropped, 1);
}

#[test]
fn bytes_shorter_than_the_type_are_zero_filled() {
    let domain = DomainGuard(config("bytes", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "bytes_test").expect("bus");
    let mut publisher = bus.publisher::<RawImu>().expect("publisher");
    let subscriber = bus.subscriber::<RawImu>().expect("subscriber");
    let mut m = imu(3);
    m.accel = [1.0, 2.0, 3.0];
    m.gyro_unit = 0;
    let bytes = &m.as_bytes()[..100];
    publisher.publish_bytes(bytes).expect("send");
    let too_long = vec![0u8; core::mem::size_of::<RawImu>() + 1];
    let err = publisher.publish_bytes(&too_long).expect_err("too long");
    assert!(err.to_string().contains("sensor/imu"), "{err}");
    subscriber
        .drain(|got| {
            assert_eq!(&got.as_bytes()[..100], bytes);
            assert!(got.as_bytes()[100..].iter().all(|&b| b == 0));
        })
        .expect("drain");
}

#[test]
fn a_bad_domain_is_refused_with_its_name() {
    let mut bad = config("x", Delivery::Realtime);
    bad.domain = "no/slashes".to_string();
    let err = Bus::open(bad, "bad").err().expect("refused");
    assert!(err.to_string().contains("no/slashes"), "{err}");
}

/// The build that ships has no copy transport, and says how to get it rather than falling
/// back to zero-copy (a measurement would then compare zero-copy with itself).
#[cfg(not(feature = "copy-transport"))]
#[test]
fn a_build_without_the_copy_transport_refuses_it_by_name() {
    let config = BusConfig {
        transport: aeos_bus::Transport::Copy,
        ..config("nocopy", Delivery::Realtime)
    };
    assert!(!config.transport.is_built());
    match Bus::open(config, "nocopy_test") {
        Err(e @ aeos_bus::BusError::TransportNotBuilt { .. }) => {
            assert!(e.to_string().contains("--features copy-transport"), "{e}")
        }
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("a bus without the copy transport opened with it"),
    }
}
