//! The transport hop benchmark across real processes: the peer is the `aeos-bench-peer`
//! binary of this crate. Correctness only; timing is never asserted here.

use std::process::{Command, Stdio};
use std::time::Duration;

use aeos_bench::transport::{run_hop_bench, BenchError, HopBenchConfig, WakeMode};
use aeos_types::{LidarScan, SCAN_MAX_POINTS};

fn spawn_peer(args: &[String]) -> std::io::Result<std::process::Child> {
    Command::new(env!("CARGO_BIN_EXE_aeos-bench-peer"))
        .args(args)
        .stdin(Stdio::null())
        .spawn()
}

fn tiny() -> HopBenchConfig {
    HopBenchConfig {
        messages: 20,
        warmup: 5,
        period: Duration::from_millis(1),
        points: SCAN_MAX_POINTS,
        wake: vec![WakeMode::Event],
    }
}

#[test]
fn both_transports_deliver_every_measured_scan_to_another_process() {
    let config = tiny();
    let full = run_hop_bench(&config, &spawn_peer).expect("benchmark");
    eprintln!("{}", full.to_markdown());
    assert_eq!(full.payload_bytes, size_of::<LidarScan>());
    assert_eq!(full.points, SCAN_MAX_POINTS);
    assert_eq!(full.modes.len(), 1);
    let report = full.mode(WakeMode::Event).expect("event mode");
    // Every measured message was received, or (zero-copy only, real-time delivery) counted
    // as dropped by the publisher because the peer fell behind: that depends on the load of
    // the machine, like timing, so it is reported, not failed on. The benchmark itself
    // checks that the peer's count and the publisher's add up.
    assert_eq!(report.copy.n, config.messages as u64, "{:?}", report.copy);
    assert_eq!(
        report.zero_copy.n + report.zero_copy_lost,
        config.messages as u64,
        "{:?}",
        report.zero_copy
    );
    if report.zero_copy_lost > 0 {
        eprintln!(
            "note: {} zero-copy message(s) dropped",
            report.zero_copy_lost
        );
    }
    for (name, summary) in [("zero-copy", &report.zero_copy), ("copy", &report.copy)] {
        assert!(summary.n > 0, "{name}: nothing measured");
        assert!(
            summary.min_us > 0.0,
            "{name}: a latency was not positive: {summary:?}"
        );
        assert!(summary.p50_us <= summary.p99_us && summary.p99_us <= summary.max_us);
    }
    assert!(report.p50_ratio > 0.0 && report.p99_ratio > 0.0);
    let md = full.to_markdown();
    assert!(
        md.contains("| zero-copy (aeos-bus, iceoryx2) | event |"),
        "{md}"
    );
    assert!(md.contains("| copy (Unix socket) | event | 20 |"), "{md}");
    assert_no_leftovers();
}

#[test]
fn a_polling_receiver_gets_every_scan_in_order_on_both_transports() {
    // A handful of messages, far enough apart that a spinning peer never falls 4 periods
    // (the subscriber buffer) behind. The peer itself fails the run on a sequence number that
    // goes backwards (and, on the socket, on any gap), on a scan whose first or last point is
    // not the one written, and the publisher's drop count and the peer's receipts must add
    // up; here every message must also have been received.
    let config = HopBenchConfig {
        messages: 10,
        warmup: 2,
        period: Duration::from_millis(10),
        wake: vec![WakeMode::Poll],
        ..tiny()
    };
    let report = run_hop_bench(&config, &spawn_peer).expect("benchmark");
    eprintln!("{}", report.to_markdown());
    assert_eq!(report.modes.len(), 1);
    assert!(report.mode(WakeMode::Event).is_none());
    let poll = report.mode(WakeMode::Poll).expect("poll mode");
    assert_eq!(poll.copy.n, 10, "{:?}", poll.copy);
    assert_eq!(poll.zero_copy.n, 10, "{:?}", poll.zero_copy);
    assert_eq!(poll.zero_copy_lost, 0);
    let md = report.to_markdown();
    assert!(
        md.contains("| zero-copy (aeos-bus, iceoryx2) | poll | 10 |"),
        "{md}"
    );
    assert!(md.contains("| copy (Unix socket) | poll | 10 |"), "{md}");
    assert!(md.contains("keeps one core busy"), "{md}");
    assert!(!md.contains("| event |"), "{md}");
    assert_no_leftovers();
}

#[test]
fn both_wake_modes_run_in_one_report() {
    let config = HopBenchConfig {
        messages: 5,
        warmup: 1,
        period: Duration::from_millis(10),
        wake: WakeMode::ALL.to_vec(),
        ..tiny()
    };
    let report = run_hop_bench(&config, &spawn_peer).expect("benchmark");
    let wakes: Vec<_> = report.modes.iter().map(|m| m.wake).collect();
    assert_eq!(wakes, [WakeMode::Event, WakeMode::Poll]);
    for m in &report.modes {
        assert_eq!(m.copy.n, 5, "{}: {:?}", m.wake, m.copy);
        assert_eq!(m.zero_copy.n + m.zero_copy_lost, 5, "{}", m.wake);
    }
    let md = report.to_markdown();
    assert!(md.contains("copy / zero-copy, event:"), "{md}");
    assert!(md.contains("copy / zero-copy, poll:"), "{md}");
    assert_no_leftovers();
}

fn assert_no_leftovers() {
    // Nothing left behind: the socket file and the results files are removed.
    let tmp = std::env::temp_dir();
    let leftovers: Vec<_> = std::fs::read_dir(&tmp)
        .expect("temp dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&format!("aeos-bench-{}_", std::process::id())))
        .collect();
    assert!(
        leftovers.is_empty(),
        "left in {}: {leftovers:?}",
        tmp.display()
    );
}

#[test]
fn a_peer_that_dies_at_once_is_an_error_naming_it() {
    let spawn = |_: &[String]| Command::new("sh").args(["-c", "exit 3"]).spawn();
    let err = run_hop_bench(&tiny(), &spawn).expect_err("must fail");
    assert!(
        matches!(err, BenchError::PeerExited { .. }),
        "unexpected error: {err}"
    );
    let text = err.to_string();
    assert!(
        text.contains("peer process") && text.contains("exit status: 3"),
        "{text}"
    );
}

#[test]
fn a_peer_that_never_subscribes_times_out_and_is_killed() {
    // Takes the handshake timeout (10 s): the benchmark must give up, not hang.
    let spawn = |_: &[String]| Command::new("sleep").arg("600").spawn();
    let start = std::time::Instant::now();
    let err = run_hop_bench(&tiny(), &spawn).expect_err("must fail");
    assert!(matches!(err, BenchError::PeerTimeout { .. }), "{err}");
    assert!(err.to_string().contains("subscribe"), "{err}");
    // Generous bound on purpose: this checks "no hang", not speed.
    assert!(start.elapsed() < Duration::from_secs(120));
}

#[test]
fn a_peer_that_leaves_in_the_middle_is_an_error_naming_it() {
    // The real peer, told to expect fewer messages: it exits while the publisher still sends.
    let spawn = |args: &[String]| {
        let mut args = args.to_vec();
        let at = args
            .iter()
            .position(|a| a == "--messages")
            .expect("--messages")
            + 1;
        args[at] = "2".into();
        spawn_peer(&args)
    };
    let err = run_hop_bench(&tiny(), &spawn).expect_err("must fail");
    assert!(matches!(err, BenchError::PeerExited { .. }), "{err}");
    assert!(err.to_string().contains("received every message"), "{err}");
}

#[test]
fn a_peer_with_bad_arguments_reports_why() {
    // The real peer, but told a transport that does not exist: it exits with an error.
    let spawn = |args: &[String]| {
        let mut args = args.to_vec();
        args[0] = "carrier-pigeon".into();
        spawn_peer(&args)
    };
    let err = run_hop_bench(&tiny(), &spawn).expect_err("must fail");
    assert!(matches!(err, BenchError::PeerExited { .. }), "{err}");
}

#[test]
fn an_invalid_configuration_is_refused_before_anything_starts() {
    let spawn = |_: &[String]| -> std::io::Result<std::process::Child> {
        panic!("no peer may be started for an invalid configuration")
    };
    let mut config = tiny();
    config.points = SCAN_MAX_POINTS + 1;
    let err = run_hop_bench(&config, &spawn).expect_err("refused");
    assert!(err.to_string().contains("points"), "{err}");
}
