//! The copy transport (`Transport::Copy`): the same publisher, loan, subscriber and waiter
//! as zero-copy, the bytes moved through Unix domain sockets.

mod common;

use std::time::{Duration, Instant};

use aeos_bus::{
    Bus, BusConfig, BusError, Delivery, Publisher, Subscriber, Transport, Waiter, Wake,
};
use aeos_types::{LidarScan, Message, ScanPoint, ServiceStatus, Stage, SCAN_MAX_POINTS};
use common::{wait_until, DomainGuard};

fn config(test: &str, delivery: Delivery) -> BusConfig {
    BusConfig {
        domain: format!("c{}_{test}", std::process::id()),
        delivery,
        max_block: Duration::from_secs(5),
        transport: Transport::Copy,
        iceoryx2_config: None,
    }
}

/// A scan of `len` points whose every byte depends on `seq`.
fn fill(scan: &mut LidarScan, seq: u64, len: usize) {
    scan.trace.seq = seq;
    scan.trace.stamp(Stage::Ingest, 1_000 + seq);
    scan.end_time_ns = seq * 100_000_000;
    scan.len = len as u32;
    for (i, p) in scan.points[..len].iter_mut().enumerate() {
        let v = (seq as usize * 31 + i) as f32;
        *p = ScanPoint {
            x: v,
            y: -v,
            z: 0.5 * v,
            intensity: (i % 255) as f32,
            offset_ns: i as u32,
            rotor_angle: seq as f32,
        };
    }
}

fn expected(seq: u64, len: usize) -> Vec<u8> {
    let mut scan: Box<LidarScan> = bytemuck::zeroed_box();
    fill(&mut scan, seq, len);
    scan.as_bytes().to_vec()
}

fn send_scan(publisher: &mut Publisher<LidarScan>, seq: u64, len: usize) -> usize {
    let mut loan = publisher.loan_zeroed().expect("loan");
    assert!(loan.as_bytes().iter().all(|&b| b == 0), "a loan is zeroed");
    fill(&mut loan, seq, len);
    loan.send().expect("send")
}

/// Waits (through the waiter, which connects, and receives, which notices a publisher gone)
/// until the publisher sees `n` subscribers; nothing must have been sent yet.
fn await_subscribers<T: Message>(
    publisher: &Publisher<T>,
    subscriber: &Subscriber<T>,
    waiter: &Waiter,
    n: usize,
) {
    let start = Instant::now();
    while publisher.subscriber_count() < n {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "no subscriber came"
        );
        waiter.wait(Duration::from_millis(5)).expect("wait");
        assert_eq!(subscriber.drain(|_| {}).expect("drain"), 0);
    }
}

fn drain_bytes(subscriber: &Subscriber<LidarScan>) -> Vec<Vec<u8>> {
    let mut got = Vec::new();
    subscriber
        .drain(|scan| got.push(scan.as_bytes().to_vec()))
        .expect("drain");
    got
}

#[test]
fn scans_arrive_byte_identical_in_order_and_wake_the_waiter() {
    let domain = DomainGuard(config("order", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "order_test").expect("bus");
    let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
    let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
    let waiter = bus.waiter().expect("waiter");
    let _attached = waiter.attach(&subscriber).expect("attach");
    await_subscribers(&publisher, &subscriber, &waiter, 1);
    assert_eq!(subscriber.publisher_count(), 1);
    assert_eq!(
        waiter.wait(Duration::from_millis(10)).expect("wait"),
        Wake::Timeout
    );

    // Long, short, empty and full scans: a short one after a long one must not keep the
    // long one's points.
    let lens = [20_000, 3, 0, SCAN_MAX_POINTS, 100, 17_000, 1];
    let mut want = Vec::new();
    for (seq, &len) in lens.iter().enumerate() {
        assert_eq!(send_scan(&mut publisher, seq as u64, len), 1);
        want.push(expected(seq as u64, len));
        if seq % 3 == 0 && seq + 1 < lens.len() {
            continue; // some stay queued, to be drained together
        }
        let mut got = Vec::new();
        while got.len() < want.len() {
            assert_eq!(
                waiter.wait(Duration::from_secs(5)).expect("wait"),
                Wake::Events
            );
            got.extend(drain_bytes(&subscriber));
        }
        assert!(got == want, "messages differ (seq {seq})");
        want.clear();
    }
    assert_eq!(publisher.stats().sent, lens.len() as u64);
    assert_eq!(publisher.stats().dropped, 0);
    let stats = subscriber.stats();
    assert_eq!((stats.received, stats.gaps), (lens.len() as u64, 0));
    assert_eq!(
        waiter.wait(Duration::from_millis(10)).expect("wait"),
        Wake::Timeout
    );
}

#[test]
fn bytes_go_out_as_given_and_the_rest_is_zero() {
    let domain = DomainGuard(config("bytes", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "bytes_test").expect("bus");
    let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
    let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
    let waiter = bus.waiter().expect("waiter");
    let _attached = waiter.attach(&subscriber).expect("attach");
    await_subscribers(&publisher, &subscriber, &waiter, 1);
    let full = expected(4, 500);
    let cut = LidarScan::TYPE_NAME.len(); // any prefix
    publisher.publish_bytes(&full).expect("send full");
    publisher.publish_bytes(&full[..cut]).expect("send cut");
    let too_long = vec![0u8; full.len() + 1];
    let err = publisher.publish_bytes(&too_long).expect_err("too long");
    assert!(err.to_string().contains("lidar/scan"), "{err}");
    let mut got = Vec::new();
    while got.len() < 2 {
        waiter.wait(Duration::from_secs(5)).expect("wait");
        got.extend(drain_bytes(&subscriber));
    }
    assert!(got[0] == full);
    assert_eq!(&got[1][..cut], &full[..cut]);
    assert!(got[1][cut..].iter().all(|&b| b == 0));
}

#[test]
fn lossless_loses_nothing_to_a_slow_subscriber() {
    const N: u64 = 120;
    let domain = DomainGuard(config("lossless", Delivery::Lossless));
    let bus = Bus::open(domain.0.clone(), "lossless_pub").expect("bus");
    let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
    let reader_config = domain.0.clone();
    let reader = std::thread::spawn(move || {
        let bus = Bus::open(reader_config, "lossless_sub").expect("bus");
        let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
        let waiter = bus.waiter().expect("waiter");
        let _attached = waiter.attach(&subscriber).expect("attach");
        let mut seqs = Vec::new();
        let mut bad = 0;
        while (seqs.len() as u64) < N {
            if waiter.wait(Duration::from_secs(10)).expect("wait") == Wake::Timeout {
                break;
            }
            subscriber
                .drain(|scan| {
                    let seq = scan.trace.seq;
                    if scan.as_bytes() != expected(seq, SCAN_MAX_POINTS).as_slice() {
                        bad += 1;
                    }
                    seqs.push(seq);
                })
                .expect("drain");
            // A slow consumer, paced on purpose (not a wait for anything): the publisher
            // has to wait for it.
            std::thread::sleep(Duration::from_millis(2));
        }
        (seqs, bad, subscriber.stats())
    });
    wait_until("a subscriber", Duration::from_secs(5), || {
        publisher.subscriber_count() >= 1
    });
    for seq in 0..N {
        assert_eq!(send_scan(&mut publisher, seq, SCAN_MAX_POINTS), 1);
    }
    let (seqs, bad, stats) = reader.join().expect("reader");
    assert_eq!(publisher.stats().dropped, 0);
    assert_eq!(seqs, (0..N).collect::<Vec<_>>());
    assert_eq!(bad, 0, "messages differ from what was sent");
    assert_eq!(stats.gaps, 0);
}

#[test]
fn realtime_drops_for_a_full_subscriber_and_counts_it() {
    const N: u64 = 60;
    let domain = DomainGuard(config("drop", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "drop_test").expect("bus");
    let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
    let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
    let waiter = bus.waiter().expect("waiter");
    let _attached = waiter.attach(&subscriber).expect("attach");
    await_subscribers(&publisher, &subscriber, &waiter, 1);
    // The subscriber reads nothing while 60 full scans (35 MB) go out.
    let mut delivered = 0;
    for seq in 0..N {
        delivered += send_scan(&mut publisher, seq, SCAN_MAX_POINTS) as u64;
    }
    let dropped = publisher.stats().dropped;
    assert!(dropped > 0, "a full socket drops");
    assert_eq!(delivered + dropped, N);
    let mut seqs = Vec::new();
    let next = || {
        let mut seqs = Vec::new();
        while waiter.wait(Duration::from_millis(50)).expect("wait") == Wake::Events {
            subscriber
                .drain(|scan| seqs.push(scan.trace.seq))
                .expect("drain");
        }
        seqs
    };
    seqs.extend(next());
    // The oldest were kept, the newest dropped; the stream is intact for the next one.
    assert_eq!(seqs, (0..delivered).collect::<Vec<_>>());
    assert_eq!(send_scan(&mut publisher, N, 10), 1);
    assert_eq!(next(), [N]);
    assert_eq!(subscriber.stats().gaps, dropped);
}

#[test]
fn a_subscriber_made_before_its_publisher_connects_when_it_comes() {
    let domain = DomainGuard(config("early", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "early_test").expect("bus");
    let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
    let waiter = bus.waiter().expect("waiter");
    let _attached = waiter.attach(&subscriber).expect("attach");
    assert_eq!(subscriber.publisher_count(), 0);
    assert_eq!(
        waiter.wait(Duration::from_millis(20)).expect("wait"),
        Wake::Timeout
    );
    assert_eq!(subscriber.drain(|_| {}).expect("drain"), 0);

    let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
    await_subscribers(&publisher, &subscriber, &waiter, 1);
    send_scan(&mut publisher, 0, 42);
    assert_eq!(
        waiter.wait(Duration::from_secs(5)).expect("wait"),
        Wake::Events
    );
    assert!(drain_bytes(&subscriber) == [expected(0, 42)]);
}

#[test]
fn a_restarted_publisher_is_reconnected_to() {
    let domain = DomainGuard(config("restart", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "restart_test").expect("bus");
    let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
    let waiter = bus.waiter().expect("waiter");
    let _attached = waiter.attach(&subscriber).expect("attach");
    let mut seqs = Vec::new();
    let take = |until: usize, seqs: &mut Vec<u64>| {
        let start = Instant::now();
        while seqs.len() < until && start.elapsed() < Duration::from_secs(5) {
            waiter.wait(Duration::from_millis(20)).expect("wait");
            subscriber
                .drain(|scan| seqs.push(scan.trace.seq))
                .expect("drain");
        }
    };
    for round in 0..2 {
        let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
        await_subscribers(&publisher, &subscriber, &waiter, 1);
        for seq in 0..3 {
            send_scan(&mut publisher, seq, 1000);
        }
        take(3 * (round + 1), &mut seqs);
        // The publisher goes away: its socket file with it.
    }
    assert_eq!(seqs, [0, 1, 2, 0, 1, 2]);
    let stats = subscriber.stats();
    assert_eq!((stats.received, stats.resets), (6, 1));
    // The subscriber notices the publisher is gone and keeps waiting without error.
    for _ in 0..5 {
        waiter.wait(Duration::from_millis(20)).expect("wait");
        assert_eq!(subscriber.drain(|_| {}).expect("drain"), 0);
    }
    assert_eq!(subscriber.publisher_count(), 0);
}

#[test]
fn one_live_publisher_per_topic_and_stale_sockets_are_replaced() {
    let domain = DomainGuard(config("taken", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "taken_test").expect("bus");
    let path = aeos_bus::user_space::user_space()
        .expect("user space")
        .socket_dir(&domain.0.domain)
        .join("lidar_scan.sock");
    {
        let _first = bus.publisher::<LidarScan>().expect("publisher");
        assert!(path.exists());
        match bus.publisher::<LidarScan>() {
            Err(e @ BusError::TopicTaken { .. }) => {
                let text = e.to_string();
                assert!(text.contains("lidar/scan"), "{text}");
                assert!(text.contains(&path.display().to_string()), "{text}");
            }
            Err(e) => panic!("wrong error: {e}"),
            Ok(_) => panic!("a second publisher was allowed"),
        }
    }
    assert!(!path.exists(), "the socket is removed with its publisher");
    // A socket file left by a killed process (bound, nobody listening), in the directory
    // as the transport makes it.
    use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
    let dir = path.parent().expect("dir");
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .expect("dir");
    drop(std::os::unix::net::UnixListener::bind(&path).expect("stale"));
    assert!(path.exists());
    {
        let _replaced = bus
            .publisher::<LidarScan>()
            .expect("replaces the stale socket");
    }
    // A directory another user may write to (and so could have put a socket of their own
    // in) is refused, naming it.
    std::fs::create_dir_all(dir).expect("dir");
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o777)).expect("chmod");
    match bus.publisher::<LidarScan>() {
        Err(e) => {
            let text = e.to_string();
            assert!(
                text.contains(&dir.display().to_string()) && text.contains("mode 777"),
                "{text}"
            );
        }
        Ok(_) => panic!("a world-writable socket directory was trusted"),
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_status_topic_stays_on_shared_memory_and_wakes_a_copy_waiter() {
    let domain = DomainGuard(config("status", Delivery::Realtime));
    let bus = Bus::open(domain.0.clone(), "status_test").expect("bus");
    let mut publisher = bus.publisher::<ServiceStatus>().expect("publisher");
    let subscriber = bus.subscriber::<ServiceStatus>().expect("subscriber");
    let waiter = bus.waiter().expect("waiter");
    let _attached = waiter.attach(&subscriber).expect("attach");
    assert!(!std::path::Path::new(&format!(
        "/tmp/aeos-{}-uds/aeos_status.sock",
        domain.0.domain
    ))
    .exists());
    assert_eq!(
        waiter.wait(Duration::from_millis(10)).expect("wait"),
        Wake::Timeout
    );
    publisher.loan_zeroed().expect("loan").send().expect("send");
    assert_eq!(
        waiter.wait(Duration::from_secs(5)).expect("wait"),
        Wake::Events
    );
    assert_eq!(subscriber.drain(|_| {}).expect("drain"), 1);
}

/// The publishing side of the two-process test, run by the test binary in a child process.
#[test]
fn peer_process_publisher() {
    let Ok(domain) = std::env::var("AEOS_COPY_TEST_PEER") else {
        return; // only as the child of the test below
    };
    let mut config = config("x", Delivery::Lossless);
    config.domain = domain;
    let bus = Bus::open(config, "peer_pub").expect("bus");
    let mut publisher = bus.publisher::<LidarScan>().expect("publisher");
    wait_until("a subscriber", Duration::from_secs(10), || {
        publisher.subscriber_count() >= 1
    });
    for seq in 0..PEER_MESSAGES {
        send_scan(&mut publisher, seq, peer_len(seq));
    }
    assert_eq!(publisher.stats().dropped, 0);
    // Stay until the subscriber has read everything and hung up (the test below does so
    // when it has every message, or has given up).
    wait_until("the subscriber to hang up", Duration::from_secs(60), || {
        publisher.subscriber_count() == 0
    });
}

const PEER_MESSAGES: u64 = 80;

fn peer_len(seq: u64) -> usize {
    (seq as usize * 7919) % (SCAN_MAX_POINTS + 1)
}

#[test]
fn a_publisher_in_another_process_delivers_every_message_unchanged() {
    let domain = DomainGuard(config("procs", Delivery::Lossless));
    let bus = Bus::open(domain.0.clone(), "procs_sub").expect("bus");
    let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
    let waiter = bus.waiter().expect("waiter");
    let attached = waiter.attach(&subscriber).expect("attach");
    let exe = std::env::current_exe().expect("test binary");
    let mut child = std::process::Command::new(exe)
        .args(["--exact", "peer_process_publisher", "--test-threads", "1"])
        .env("AEOS_COPY_TEST_PEER", &domain.0.domain)
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("spawn the peer");
    let (mut seqs, mut bad) = (Vec::new(), 0);
    let start = Instant::now();
    while (seqs.len() as u64) < PEER_MESSAGES && start.elapsed() < Duration::from_secs(30) {
        waiter.wait(Duration::from_millis(50)).expect("wait");
        subscriber
            .drain(|scan| {
                let seq = scan.trace.seq;
                if scan.as_bytes() != expected(seq, peer_len(seq)).as_slice() {
                    bad += 1;
                }
                seqs.push(seq);
            })
            .expect("drain");
    }
    // Hanging up tells the peer it may go.
    drop(attached);
    drop(subscriber);
    let status = child.wait().expect("peer");
    assert!(status.success(), "peer failed: {status}");
    assert_eq!(seqs, (0..PEER_MESSAGES).collect::<Vec<_>>());
    assert_eq!(bad, 0, "messages differ from what was sent");
}
