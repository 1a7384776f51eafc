//! The parent (publisher) side: both transports in each wake mode, one peer process each.

use std::io;
use std::process::Child;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use aeos_types::LidarScan;

use super::peer_process::Peer;
use super::{socket, zero_copy};
use super::{BenchError, HopBenchConfig, HopReport, LatencySummary, WakeReport, RECEIVER_READS};

static RUNS: AtomicU64 = AtomicU64::new(0);

/// Runs both transports, zero-copy first, in each wake mode of the configuration in turn.
/// `spawn_peer(args)` must start the subscriber side as a separate process that calls
/// [`run_hop_peer`] with `args`.
pub fn run_hop_bench(
    config: &HopBenchConfig,
    spawn_peer: &dyn Fn(&[String]) -> io::Result<Child>,
) -> Result<HopReport, BenchError> {
    config.check()?;
    // Unique per process and run: tests may run several benchmarks in one process.
    let tag = format!(
        "{}_{}",
        std::process::id(),
        RUNS.fetch_add(1, Ordering::Relaxed)
    );
    tracing::info!(
        "transport hop benchmark: {} + {} warm-up messages every {:?}, {} points, wake {:?}",
        config.messages,
        config.warmup,
        config.period,
        config.points,
        config.wake
    );
    let scratch = super::results::scratch_dir().map_err(|e| {
        BenchError::Setup(format!(
            "cannot create the benchmark's private directory: {e}"
        ))
    })?;
    let mut modes = Vec::with_capacity(config.wake.len());
    for &wake in &config.wake {
        tracing::info!("transport hop benchmark: wake mode {wake}");
        let tag = format!("{tag}_{wake}");
        let (zero_copy, zero_copy_lost) =
            zero_copy::measure(config, wake, spawn_peer, &tag, scratch.path())?;
        let copy = socket::measure(config, wake, spawn_peer, &tag, scratch.path())?;
        let ratio = |q: f64| {
            let zc = zero_copy.value_at_quantile(q) as f64;
            copy.value_at_quantile(q) as f64 / zc
        };
        modes.push(WakeReport {
            wake,
            zero_copy: LatencySummary::from_histogram(&zero_copy),
            copy: LatencySummary::from_histogram(&copy),
            zero_copy_lost,
            p50_ratio: ratio(0.5),
            p99_ratio: ratio(0.99),
        });
    }
    Ok(HopReport {
        payload_bytes: size_of::<LidarScan>(),
        points: config.points,
        period_us: config.period.as_secs_f64() * 1e6,
        receiver_reads: RECEIVER_READS.to_string(),
        modes,
    })
}

/// Sends `warmup + messages` messages, message `seq` at `start + seq * period`.
pub(super) fn paced_send(
    config: &HopBenchConfig,
    peer: &mut Peer,
    mut send: impl FnMut(u64, &mut Peer) -> Result<(), BenchError>,
) -> Result<(), BenchError> {
    let total = (config.warmup + config.messages) as u64;
    let period_ns = config.period.as_nanos() as u64;
    let start = Instant::now() + config.period;
    for seq in 0..total {
        let deadline = start + Duration::from_nanos(period_ns * seq);
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        // Before the send: after the last one the peer may rightly be gone already.
        peer.check_alive("received every message")?;
        send(seq, peer)?;
    }
    Ok(())
}
