//! The transport hop benchmark: one publish -> receive hop of a full [`LidarScan`]
//! (576,128 bytes, up to 24,000 points) between two processes, measured two ways (two
//! transports) times two wake modes in one run.
//!
//! - **zero-copy**: `aeos-bus` (iceoryx2). The publisher loans a zeroed sample in shared
//!   memory, writes every point and the trace in place, stamps `Stage::Source` with
//!   [`monotonic_ns`] immediately before `send()`.
//! - **copy**: a Unix domain stream socket, framed as the bus's copy transport frames it
//!   ([`aeos_bus::uds::frame`]). The publisher fills the same struct in a heap buffer,
//!   stamps immediately before sending it as one frame of its used bytes (all of them for a
//!   full scan); the peer reads the frame into its own preallocated buffer.
//!
//! The wake modes ([`WakeMode`]) are how the peer learns that a message is there:
//!
//! - **event**: it sleeps until woken: in its [`Waiter`] (iceoryx2 event, no spinning), then
//!   drains; or in a blocking read of the socket. Its wake-up is part of the figure.
//! - **poll**: it spins on a non-blocking receive (the subscriber's `receive_one`; a
//!   non-blocking `read` of the socket), so the figure is the transport's own cost: publish
//!   plus the bytes reaching the receiver's `&LidarScan`. It keeps one core busy.
//!
//! In every mode the peer reads, before it stamps receipt, what [`check_scan`] checks: the
//! sequence number, `Source` stamp and length in the 128-byte header and the sequence tag of
//! the first and the last used point, so that zero-copy is not a pointer pass that never
//! touches the data (4 of the message's 9,002 cache lines; see [`RECEIVER_READS`]).
//!
//! Both send the same number of messages at the same period, paced by absolute deadlines, so
//! that queues stay empty and the figure is one hop, not throughput. The latency of a message
//! is `receive stamp - send stamp` on `CLOCK_MONOTONIC`, the same clock in both processes.
//!
//! The peer is a separate process (`spawn_peer` starts it, and it calls [`run_hop_peer`]);
//! it writes its raw latencies (little-endian `u64` nanoseconds) to a file named in its
//! arguments, which the parent reads into an HdrHistogram once the peer has exited.
//!
//! [`Waiter`]: aeos_bus::Waiter

use std::fmt;
use std::fs;
use std::io::{self, Read};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use aeos_bus::uds::frame;
use aeos_bus::{monotonic_ns, Bus, BusConfig, BusError, Delivery, Subscriber, Wake};
use aeos_types::{LidarScan, Message, ScanPoint, Stage, SCAN_MAX_POINTS};
use hdrhistogram::Histogram;

/// Longest wait for the peer to subscribe (zero-copy) or connect (socket).
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);
/// The peer gives up when no message has come for this long after the first one (the
/// parent died), and the parent's socket writes give up after it (the peer is stuck).
const IDLE_TIMEOUT: Duration = Duration::from_secs(5);
/// Longest wait for the peer to exit (and write its results) after the last message.
const EXIT_TIMEOUT: Duration = Duration::from_secs(10);
/// Pause between the handshake and the first message: the bus subscriber's port is visible
/// to the publisher a moment before its wake-up listener exists.
const SETTLE: Duration = Duration::from_millis(50);
/// Interval of the end markers the zero-copy publisher sends until the peer exits, so that a
/// peer whose last message was dropped still finishes at once.
const END_MARKER_INTERVAL: Duration = Duration::from_millis(20);
/// Largest latency the histogram holds (larger ones are recorded as this).
const HISTOGRAM_MAX_NS: u64 = 60_000_000_000;

/// Idle spins of a polling peer between two looks at the clock and the stop signal.
const POLL_CHECK_EVERY: u32 = 1024;
/// Largest `warmup + messages`: the sequence tag in the points is an `f32`, exact up to 2^24.
const MAX_TOTAL_MESSAGES: usize = 1 << 24;

/// What the receiver reads of every message before it stamps receipt, as the report says it.
pub const RECEIVER_READS: &str = "the receiver stamps receipt only after reading seq, Source \
    stamp and len in the 128-byte header and the seq tag of the first and the last used point \
    (4 of 9,002 cache lines; zero-copy reads them in the publisher's shared memory, copy in \
    its own buffer once the whole frame is in)";

const RESULT_MAGIC: &[u8; 8] = b"AEOSHOP1";
const ERROR_MAGIC: &[u8; 8] = b"AEOSERR1";

/// Settings of one run of [`run_hop_bench`].
#[derive(Debug, Clone)]
pub struct HopBenchConfig {
    /// Messages measured per transport.
    pub messages: usize,
    /// Messages sent (and checked) before those, not measured.
    pub warmup: usize,
    /// Time between two sends (absolute deadlines): long enough that every hop finds empty
    /// queues.
    pub period: Duration,
    /// Points written into every scan (at most `SCAN_MAX_POINTS`); the whole struct is sent
    /// either way.
    pub points: usize,
    /// Wake modes measured, in this order, each with both transports and the same messages.
    pub wake: Vec<WakeMode>,
}

impl Default for HopBenchConfig {
    /// 2,000 messages after 100 warm-up ones, one every 2 ms, 24,000 points each; event then
    /// poll.
    fn default() -> Self {
        Self {
            messages: 2_000,
            warmup: 100,
            period: Duration::from_millis(2),
            points: SCAN_MAX_POINTS,
            wake: WakeMode::ALL.to_vec(),
        }
    }
}

/// How the receiving peer learns that a message has come.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WakeMode {
    /// It sleeps until woken (iceoryx2 event listener; blocking socket read).
    Event,
    /// It spins on a non-blocking receive and keeps one core busy.
    Poll,
}

impl WakeMode {
    pub const ALL: [WakeMode; 2] = [WakeMode::Event, WakeMode::Poll];

    /// The name in arguments and reports: `event` or `poll`.
    pub fn arg(self) -> &'static str {
        match self {
            WakeMode::Event => "event",
            WakeMode::Poll => "poll",
        }
    }

    /// `event`, `poll` or `both` (event then poll).
    pub fn parse_selection(arg: &str) -> Result<Vec<WakeMode>, BenchError> {
        match arg {
            "both" => Ok(WakeMode::ALL.to_vec()),
            _ => WakeMode::ALL
                .into_iter()
                .find(|w| w.arg() == arg)
                .map(|w| vec![w])
                .ok_or_else(|| {
                    BenchError::Config(format!(
                        "unknown wake mode {arg:?} (expected event | poll | both)"
                    ))
                }),
        }
    }
}

impl fmt::Display for WakeMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.arg())
    }
}

/// Percentiles of one transport's latencies, in microseconds rounded to 0.1 us.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LatencySummary {
    pub n: u64,
    pub min_us: f64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
}

impl LatencySummary {
    /// Summarises a histogram of latencies recorded in nanoseconds.
    pub fn from_histogram(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self {
                n: 0,
                min_us: 0.0,
                p50_us: 0.0,
                p90_us: 0.0,
                p99_us: 0.0,
                p999_us: 0.0,
                max_us: 0.0,
                mean_us: 0.0,
            };
        }
        let us = |ns: f64| (ns / 100.0).round() / 10.0;
        let q = |quantile: f64| us(h.value_at_quantile(quantile) as f64);
        Self {
            n: h.len(),
            min_us: us(h.min() as f64),
            p50_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: us(h.max() as f64),
            mean_us: us(h.mean()),
        }
    }
}

/// Both transports side by side, in every wake mode measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HopReport {
    /// Bytes of one message (`size_of::<LidarScan>()`), the same on both transports.
    pub payload_bytes: usize,
    /// Points written into each message.
    pub points: usize,
    /// Time between two sends, in microseconds.
    pub period_us: f64,
    /// What the receiver reads of each message before it stamps receipt.
    pub receiver_reads: String,
    /// One per wake mode, in the order measured.
    pub modes: Vec<WakeReport>,
}

/// Both transports in one wake mode.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WakeReport {
    pub wake: WakeMode,
    pub zero_copy: LatencySummary,
    pub copy: LatencySummary,
    /// Measured messages that reached no subscriber, counted by the publisher: real-time
    /// delivery drops a sample when the peer's buffer is full (it fell behind by
    /// `LidarScan::SUBSCRIBER_BUFFER` periods); 0 when the hop keeps up. `zero_copy.n` plus
    /// this is always `messages`. The socket loses nothing: a slow reader blocks the writer.
    pub zero_copy_lost: u64,
    /// Median of copy / median of zero-copy (from the unrounded nanoseconds).
    pub p50_ratio: f64,
    /// 99th percentile of copy / that of zero-copy.
    pub p99_ratio: f64,
}

impl HopReport {
    /// The results of one wake mode, if it was measured.
    pub fn mode(&self, wake: WakeMode) -> Option<&WakeReport> {
        self.modes.iter().find(|m| m.wake == wake)
    }

    /// A small table, transport | wake | n | p50 | p90 | p99 | p99.9 | max in microseconds,
    /// the ratios per wake mode, and what the receiver does.
    pub fn to_markdown(&self) -> String {
        let mut s = format!(
            "Transport hop: one {} byte LidarScan ({} points) every {:.1} ms, \
             latency publish -> receive in us\n\n",
            self.payload_bytes,
            self.points,
            self.period_us / 1000.0
        );
        s.push_str("| transport | wake | n | p50 | p90 | p99 | p99.9 | max |\n");
        s.push_str("|---|---|---:|---:|---:|---:|---:|---:|\n");
        for m in &self.modes {
            for (name, l) in [
                (Transport::ZeroCopy.label(), &m.zero_copy),
                (Transport::Socket.label(), &m.copy),
            ] {
                s.push_str(&format!(
                    "| {name} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |\n",
                    m.wake, l.n, l.p50_us, l.p90_us, l.p99_us, l.p999_us, l.max_us
                ));
            }
        }
        s.push('\n');
        for m in &self.modes {
            s.push_str(&format!(
                "copy / zero-copy, {}: p50 x{:.1}, p99 x{:.1}\n",
                m.wake, m.p50_ratio, m.p99_ratio
            ));
        }
        for m in &self.modes {
            if m.zero_copy_lost > 0 {
                s.push_str(&format!(
                    "zero-copy, {}: {} measured message(s) dropped by real-time delivery\n",
                    m.wake, m.zero_copy_lost
                ));
            }
        }
        s.push_str(&format!("\nWhat is touched: {RECEIVER_READS}.\n"));
        for m in &self.modes {
            s.push_str(match m.wake {
                WakeMode::Event => {
                    "event: the receiver sleeps until woken (iceoryx2 event listener; blocking \
                     socket read): its wake-up is in the figure.\n"
                }
                WakeMode::Poll => {
                    "poll: the receiver spins on a non-blocking receive (iceoryx2 subscriber \
                     receive; non-blocking socket read) and keeps one core busy while it runs; \
                     nothing is pinned. The copy publisher still waits for room in the socket \
                     buffer when a frame is larger than it.\n"
                }
            });
        }
        s
    }
}

/// The two ways a message crosses from publisher to subscriber.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// `aeos-bus`: iceoryx2 shared memory, event wake-up.
    ZeroCopy,
    /// A Unix domain stream socket: the bytes are copied in and out of the kernel.
    Socket,
}

impl Transport {
    /// The name in peer arguments.
    fn arg(self) -> &'static str {
        match self {
            Transport::ZeroCopy => "zero-copy",
            Transport::Socket => "socket",
        }
    }

    fn from_arg(arg: &str) -> Option<Self> {
        [Transport::ZeroCopy, Transport::Socket]
            .into_iter()
            .find(|t| t.arg() == arg)
    }

    /// The name in reports.
    pub fn label(self) -> &'static str {
        match self {
            Transport::ZeroCopy => "zero-copy (aeos-bus, iceoryx2)",
            Transport::Socket => "copy (Unix socket)",
        }
    }
}

impl fmt::Display for Transport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// Why the benchmark (or its peer) failed; every variant names the transport and what failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("invalid transport benchmark configuration: {0}")]
    Config(String),
    #[error("{transport}: {what}: {source}")]
    Bus {
        transport: Transport,
        what: &'static str,
        source: BusError,
    },
    #[error("{transport}: cannot {what} socket {path}: {source}")]
    Socket {
        transport: Transport,
        what: &'static str,
        path: PathBuf,
        source: io::Error,
    },
    #[error("{transport}: cannot start the peer process: {source}")]
    Spawn {
        transport: Transport,
        source: io::Error,
    },
    #[error("{transport}: cannot check on the peer process (pid {pid}): {source}")]
    PeerWait {
        transport: Transport,
        pid: u32,
        source: io::Error,
    },
    #[error("{transport}: the peer process (pid {pid}) exited with {status} before it {phase}{}",
        detail.as_deref().map(|d| format!(": {d}")).unwrap_or_default())]
    PeerExited {
        transport: Transport,
        pid: u32,
        status: ExitStatus,
        phase: &'static str,
        /// The peer's own error message, if it could write one.
        detail: Option<String>,
    },
    #[error("{transport}: the peer process (pid {pid}) did not {what} within {timeout:?}")]
    PeerTimeout {
        transport: Transport,
        pid: u32,
        what: &'static str,
        timeout: Duration,
    },
    #[error("{transport}: peer results {path}: {reason}")]
    Results {
        transport: Transport,
        path: PathBuf,
        reason: String,
    },
    #[error("{transport}: the peer received none of the {expected} messages")]
    NoMessages { transport: Transport, expected: u64 },
    #[error("{transport}: message seq {seq}: {reason}")]
    Payload {
        transport: Transport,
        seq: u64,
        reason: String,
    },
    #[error("{transport}: {what} timed out after {timeout:?}")]
    Timeout {
        transport: Transport,
        what: String,
        timeout: Duration,
    },
    #[error("transport peer arguments {args:?}: {reason}")]
    PeerArgs { args: Vec<String>, reason: String },
    #[error("{transport}: stopped by a signal")]
    Interrupted { transport: Transport },
}

fn bus_error(transport: Transport, what: &'static str) -> impl FnOnce(BusError) -> BenchError {
    move |source| BenchError::Bus {
        transport,
        what,
        source,
    }
}

fn socket_error<'a>(
    what: &'static str,
    path: &'a Path,
) -> impl FnOnce(io::Error) -> BenchError + 'a {
    move |source| BenchError::Socket {
        transport: Transport::Socket,
        what,
        path: path.to_path_buf(),
        source,
    }
}

// ---------------------------------------------------------------------------------------
// The payload
// ---------------------------------------------------------------------------------------

/// Writes message `seq` with `points` cheap deterministic points (everything but the
/// `Source` stamp, which is taken just before the send).
fn fill_scan(scan: &mut LidarScan, seq: u64, points: usize) {
    let n = points.min(SCAN_MAX_POINTS);
    scan.trace.seq = seq;
    scan.trace.origin_time_ns = seq * 100_000_000;
    scan.start_time_ns = scan.trace.origin_time_ns;
    scan.end_time_ns = scan.start_time_ns + 100_000_000;
    scan.sensor_id = 1;
    scan.len = n as u32;
    let tag = seq as f32;
    for (i, p) in scan.points[..n].iter_mut().enumerate() {
        *p = ScanPoint {
            x: i as f32,
            y: tag,
            z: 1.0,
            intensity: (i & 0xff) as f32,
            offset_ns: i as u32 * 4_000,
            rotor_angle: 0.5,
        };
    }
}

/// Reads what [`fill_scan`] wrote that a receiver can check without knowing more: the
/// length, the `Source` stamp, and the sequence tag of the first and the last point (the
/// header's two cache lines, the first point's and the last point's: see [`RECEIVER_READS`]).
fn check_scan(scan: &LidarScan, points: usize) -> Result<(), String> {
    let n = points.min(SCAN_MAX_POINTS);
    if scan.len as usize != n {
        return Err(format!("len {} instead of {n}", scan.len));
    }
    if let Some(first) = scan.points().first() {
        let expected_y = scan.trace.seq as f32;
        if first.x != 0.0 || first.y != expected_y || first.offset_ns != 0 {
            return Err(format!(
                "first point {first:?} is not the one written (x 0, y {expected_y})"
            ));
        }
    }
    if let Some(last) = scan.points().last() {
        let expected_x = (n - 1) as f32;
        let expected_y = scan.trace.seq as f32;
        if last.x != expected_x || last.y != expected_y || last.offset_ns != (n as u32 - 1) * 4_000
        {
            return Err(format!(
                "last point {last:?} is not the one written (x {expected_x}, y {expected_y})"
            ));
        }
    }
    if scan.trace.stamp_of(Stage::Source).is_none() {
        return Err("no Source stamp".to_string());
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The parent (publisher) side
// ---------------------------------------------------------------------------------------

static RUNS: AtomicU64 = AtomicU64::new(0);

/// Runs both transports, zero-copy first, in each wake mode of the configuration in turn.
/// `spawn_peer(args)` must start the subscriber side as a separate process that calls
/// [`run_hop_peer`] with `args`.
pub fn run_hop_bench(
    config: &HopBenchConfig,
    spawn_peer: &dyn Fn(&[String]) -> io::Result<Child>,
) -> Result<HopReport, BenchError> {
    if config.messages == 0 {
        return Err(BenchError::Config("messages must be at least 1".into()));
    }
    if config.points == 0 || config.points > SCAN_MAX_POINTS {
        return Err(BenchError::Config(format!(
            "points must be 1..={SCAN_MAX_POINTS}, not {}",
            config.points
        )));
    }
    if config.period.is_zero() {
        return Err(BenchError::Config("period must be positive".into()));
    }
    if config.messages.saturating_add(config.warmup) > MAX_TOTAL_MESSAGES {
        return Err(BenchError::Config(format!(
            "messages + warmup must be at most {MAX_TOTAL_MESSAGES}"
        )));
    }
    if config.wake.is_empty() {
        return Err(BenchError::Config(
            "at least one wake mode is needed".into(),
        ));
    }
    if WakeMode::ALL
        .iter()
        .any(|w| config.wake.iter().filter(|c| *c == w).count() > 1)
    {
        return Err(BenchError::Config(format!(
            "wake modes {:?} name one twice",
            config.wake
        )));
    }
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
    let mut modes = Vec::with_capacity(config.wake.len());
    for &wake in &config.wake {
        tracing::info!("transport hop benchmark: wake mode {wake}");
        let tag = format!("{tag}_{wake}");
        let (zero_copy, zero_copy_lost) = run_zero_copy(config, wake, spawn_peer, &tag)?;
        let copy = run_socket(config, wake, spawn_peer, &tag)?;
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

/// The arguments of one peer run.
#[derive(Debug, Clone, PartialEq)]
struct PeerArgs {
    transport: Transport,
    wake: WakeMode,
    messages: u64,
    warmup: u64,
    points: usize,
    /// The peer gives up after this long in all.
    run_for: Duration,
    out: PathBuf,
    /// Zero-copy: the bus domain and iceoryx2 config file.
    domain: Option<String>,
    iceoryx2_config: Option<PathBuf>,
    /// Copy: the socket to connect to.
    socket: Option<PathBuf>,
}

impl PeerArgs {
    fn new(transport: Transport, wake: WakeMode, config: &HopBenchConfig, out: PathBuf) -> Self {
        let total = (config.messages + config.warmup) as u32;
        let run_for = HANDSHAKE_TIMEOUT + config.period * total + EXIT_TIMEOUT;
        Self {
            transport,
            wake,
            messages: config.messages as u64,
            warmup: config.warmup as u64,
            points: config.points,
            run_for,
            out,
            domain: None,
            iceoryx2_config: None,
            socket: None,
        }
    }

    fn total(&self) -> u64 {
        self.messages + self.warmup
    }

    fn to_args(&self) -> Vec<String> {
        let mut args = vec![
            self.transport.arg().to_string(),
            "--wake".into(),
            self.wake.arg().to_string(),
            "--messages".into(),
            self.messages.to_string(),
            "--warmup".into(),
            self.warmup.to_string(),
            "--points".into(),
            self.points.to_string(),
            "--run-for-ms".into(),
            self.run_for.as_millis().to_string(),
            "--out".into(),
            self.out.display().to_string(),
        ];
        if let Some(domain) = &self.domain {
            args.extend(["--domain".into(), domain.clone()]);
        }
        if let Some(path) = &self.iceoryx2_config {
            args.extend(["--iceoryx2-config".into(), path.display().to_string()]);
        }
        if let Some(path) = &self.socket {
            args.extend(["--socket".into(), path.display().to_string()]);
        }
        args
    }

    fn parse(args: &[String]) -> Result<Self, BenchError> {
        let bad = |reason: String| BenchError::PeerArgs {
            args: args.to_vec(),
            reason,
        };
        let (first, rest) = args
            .split_first()
            .ok_or_else(|| bad("expected the transport (zero-copy | socket) first".into()))?;
        let transport = Transport::from_arg(first).ok_or_else(|| {
            bad(format!(
                "unknown transport {first:?} (expected zero-copy | socket)"
            ))
        })?;
        if rest.len() % 2 != 0 {
            return Err(bad("options must come as --name value pairs".into()));
        }
        let mut wake = WakeMode::Event;
        let mut messages = None;
        let mut warmup = None;
        let mut points = None;
        let mut run_for = None;
        let mut out = None;
        let mut domain = None;
        let mut iceoryx2_config = None;
        let mut socket = None;
        for pair in rest.chunks(2) {
            let (name, value) = (pair[0].as_str(), pair[1].as_str());
            let number = || {
                value
                    .parse::<u64>()
                    .map_err(|e| bad(format!("{name} {value:?}: {e}")))
            };
            match name {
                "--wake" => {
                    wake = WakeMode::ALL
                        .into_iter()
                        .find(|w| w.arg() == value)
                        .ok_or_else(|| bad(format!("--wake {value:?}: expected event | poll")))?
                }
                "--messages" => messages = Some(number()?),
                "--warmup" => warmup = Some(number()?),
                "--points" => points = Some(number()? as usize),
                "--run-for-ms" => run_for = Some(Duration::from_millis(number()?)),
                "--out" => out = Some(PathBuf::from(value)),
                "--domain" => domain = Some(value.to_string()),
                "--iceoryx2-config" => iceoryx2_config = Some(PathBuf::from(value)),
                "--socket" => socket = Some(PathBuf::from(value)),
                other => return Err(bad(format!("unknown option {other:?}"))),
            }
        }
        let parsed = Self {
            transport,
            wake,
            messages: messages.ok_or_else(|| bad("--messages is missing".into()))?,
            warmup: warmup.unwrap_or(0),
            points: points.ok_or_else(|| bad("--points is missing".into()))?,
            run_for: run_for.ok_or_else(|| bad("--run-for-ms is missing".into()))?,
            out: out.ok_or_else(|| bad("--out is missing".into()))?,
            domain,
            iceoryx2_config,
            socket,
        };
        if parsed.points == 0 || parsed.points > SCAN_MAX_POINTS {
            return Err(bad(format!("--points must be 1..={SCAN_MAX_POINTS}")));
        }
        match transport {
            Transport::ZeroCopy if parsed.domain.is_none() => {
                Err(bad("--domain is missing".into()))
            }
            Transport::Socket if parsed.socket.is_none() => Err(bad("--socket is missing".into())),
            _ => Ok(parsed),
        }
    }
}

/// The peer process; killed and reaped on drop unless it has exited already.
struct Peer {
    /// `None` once reaped.
    child: Option<Child>,
    /// How it exited, once reaped.
    status: Option<ExitStatus>,
    pid: u32,
    transport: Transport,
    results: PathBuf,
}

impl Peer {
    fn spawn(
        spawn_peer: &dyn Fn(&[String]) -> io::Result<Child>,
        args: &PeerArgs,
    ) -> Result<Self, BenchError> {
        let child = spawn_peer(&args.to_args()).map_err(|source| BenchError::Spawn {
            transport: args.transport,
            source,
        })?;
        tracing::debug!("{}: peer process {} started", args.transport, child.id());
        Ok(Self {
            pid: child.id(),
            child: Some(child),
            status: None,
            transport: args.transport,
            results: args.out.clone(),
        })
    }

    /// An error if the peer has exited (whatever its status: it must not have yet).
    fn check_alive(&mut self, phase: &'static str) -> Result<(), BenchError> {
        match self.try_wait()? {
            None => Ok(()),
            Some(status) => Err(self.exited(status, phase)),
        }
    }

    /// Like [`Peer::check_alive`], watching for `period`.
    fn check_alive_for(&mut self, period: Duration, phase: &'static str) -> Result<(), BenchError> {
        let start = Instant::now();
        while start.elapsed() < period {
            self.check_alive(phase)?;
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }

    fn try_wait(&mut self) -> Result<Option<ExitStatus>, BenchError> {
        let Some(child) = self.child.as_mut() else {
            return Ok(self.status);
        };
        match child.try_wait() {
            Ok(Some(status)) => {
                self.child = None;
                self.status = Some(status);
                Ok(Some(status))
            }
            Ok(None) => Ok(None),
            Err(source) => Err(BenchError::PeerWait {
                transport: self.transport,
                pid: self.pid,
                source,
            }),
        }
    }

    fn exited(&self, status: ExitStatus, phase: &'static str) -> BenchError {
        BenchError::PeerExited {
            transport: self.transport,
            pid: self.pid,
            status,
            phase,
            detail: read_peer_error(&self.results),
        }
    }

    fn timeout(&self, what: &'static str, timeout: Duration) -> BenchError {
        BenchError::PeerTimeout {
            transport: self.transport,
            pid: self.pid,
            what,
            timeout,
        }
    }

    /// Waits for the peer to exit successfully, calling `meanwhile` every few milliseconds.
    fn wait_success(
        &mut self,
        timeout: Duration,
        mut meanwhile: impl FnMut() -> Result<(), BenchError>,
    ) -> Result<(), BenchError> {
        let start = Instant::now();
        loop {
            if let Some(status) = self.try_wait()? {
                return if status.success() {
                    Ok(())
                } else {
                    Err(self.exited(status, "reported its results"))
                };
            }
            if start.elapsed() > timeout {
                return Err(self.timeout("exit after the last message", timeout));
            }
            meanwhile()?;
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            if let Err(e) = child.kill() {
                tracing::warn!(
                    "{}: cannot kill peer process {}: {e}",
                    self.transport,
                    self.pid
                );
            }
            if let Err(e) = child.wait() {
                tracing::warn!(
                    "{}: cannot reap peer process {}: {e}",
                    self.transport,
                    self.pid
                );
            }
        }
    }
}

/// Removes a file when dropped (results, socket), whatever happened.
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        match fs::remove_file(&self.0) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => tracing::warn!("cannot remove {}: {e}", self.0.display()),
        }
    }
}

fn results_path(tag: &str, transport: Transport) -> PathBuf {
    std::env::temp_dir().join(format!("aeos-bench-{tag}-{}.lat", transport.arg()))
}

/// Sends `warmup + messages` messages, message `seq` at `start + seq * period`.
fn paced_send(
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

fn run_zero_copy(
    config: &HopBenchConfig,
    wake: WakeMode,
    spawn_peer: &dyn Fn(&[String]) -> io::Result<Child>,
    tag: &str,
) -> Result<(Histogram<u64>, u64), BenchError> {
    const T: Transport = Transport::ZeroCopy;
    let bus_config = BusConfig {
        domain: format!("bench{tag}"),
        delivery: Delivery::Realtime,
        // The project's iceoryx2.toml when there is one; absolute, for the peer's sake.
        iceoryx2_config: BusConfig::from_env()
            .iceoryx2_config
            .map(|p| fs::canonicalize(&p).unwrap_or(p)),
        ..BusConfig::default()
    };
    let out = results_path(tag, T);
    let _remove_results = RemoveOnDrop(out.clone());
    let mut args = PeerArgs::new(T, wake, config, out.clone());
    args.domain = Some(bus_config.domain.clone());
    args.iceoryx2_config = bus_config.iceoryx2_config.clone();

    // Returns how many measured messages reached no subscriber (real-time drops).
    let run = || -> Result<u64, BenchError> {
        let bus = Bus::open(bus_config.clone(), "bench_publisher")
            .map_err(bus_error(T, "cannot join the bus"))?;
        let mut publisher = bus
            .publisher::<LidarScan>()
            .map_err(bus_error(T, "cannot create the publisher"))?;
        let mut peer = Peer::spawn(spawn_peer, &args)?;

        let start = Instant::now();
        while publisher.subscriber_count() < 1 {
            peer.check_alive("subscribed")?;
            if start.elapsed() > HANDSHAKE_TIMEOUT {
                return Err(peer.timeout("subscribe to lidar/scan", HANDSHAKE_TIMEOUT));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        std::thread::sleep(SETTLE);

        let points = config.points;
        let warmup = args.warmup;
        let mut dropped = 0;
        paced_send(config, &mut peer, |seq, peer| {
            let mut loan = publisher
                .loan_zeroed()
                .map_err(bus_error(T, "cannot loan a sample"))?;
            fill_scan(&mut loan, seq, points);
            loan.trace.stamp(Stage::Source, monotonic_ns());
            let reached = loan.send().map_err(bus_error(T, "cannot send"))?;
            if reached == 0 {
                // Either real-time delivery dropped it (the peer's buffer was full: the
                // peer counts it as lost) or the subscriber has gone.
                peer.check_alive("received every message")?;
                if publisher.subscriber_count() == 0 {
                    // The peer is leaving: name its exit status if it comes soon.
                    peer.check_alive_for(Duration::from_secs(1), "received every message")?;
                    return Err(BenchError::Payload {
                        transport: T,
                        seq,
                        reason: "no subscriber is connected any more".into(),
                    });
                }
                tracing::debug!("{T}: message seq {seq} reached no subscriber");
                if seq >= warmup {
                    dropped += 1;
                }
            }
            Ok(())
        })?;

        // End markers (seq = total, not measured) until the peer exits, in case real-time
        // delivery dropped its last message.
        let total = args.total();
        let mut last_marker = Instant::now();
        peer.wait_success(EXIT_TIMEOUT, || {
            if last_marker.elapsed() >= END_MARKER_INTERVAL {
                last_marker = Instant::now();
                let mut loan = publisher
                    .loan_zeroed()
                    .map_err(bus_error(T, "cannot loan an end marker"))?;
                loan.trace.seq = total;
                loan.send()
                    .map_err(bus_error(T, "cannot send an end marker"))?;
            }
            Ok(())
        })?;
        Ok(dropped)
    };
    let result = run();
    // Every process of the domain has gone (the peer exited or was killed and reaped, our
    // bus was dropped): remove what is left of the domain.
    match Bus::close_domain(&bus_config) {
        Ok(left) if left.is_empty() => {}
        Ok(left) => tracing::warn!("{T}: shared memory left behind: {left:?}"),
        Err(e) => tracing::warn!("{T}: cannot close bus domain {}: {e}", bus_config.domain),
    }
    let dropped = result?;
    let outcome = read_results(T, &out)?;
    // The publisher's count of drops and the peer's count of receipts must add up.
    let measured = outcome.latencies.len() as u64;
    if measured + dropped != args.messages {
        return Err(BenchError::Results {
            transport: T,
            path: out.clone(),
            reason: format!(
                "the peer measured {measured} and the publisher saw {dropped} dropped, \
                 of {} messages sent",
                args.messages
            ),
        });
    }
    Ok((outcome.histogram(T)?, dropped))
}

fn run_socket(
    config: &HopBenchConfig,
    wake: WakeMode,
    spawn_peer: &dyn Fn(&[String]) -> io::Result<Child>,
    tag: &str,
) -> Result<Histogram<u64>, BenchError> {
    const T: Transport = Transport::Socket;
    let out = results_path(tag, T);
    let _remove_results = RemoveOnDrop(out.clone());
    let path = std::env::temp_dir().join(format!("aeos-bench-{tag}.sock"));
    let _ = fs::remove_file(&path);
    let listener = UnixListener::bind(&path).map_err(socket_error("bind", &path))?;
    let _remove_socket = RemoveOnDrop(path.clone());
    listener
        .set_nonblocking(true)
        .map_err(socket_error("configure", &path))?;
    let mut args = PeerArgs::new(T, wake, config, out.clone());
    args.socket = Some(path.clone());
    let mut peer = Peer::spawn(spawn_peer, &args)?;

    let start = Instant::now();
    let stream = loop {
        match listener.accept() {
            Ok((stream, _)) => break stream,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                peer.check_alive("connected")?;
                if start.elapsed() > HANDSHAKE_TIMEOUT {
                    return Err(peer.timeout("connect to the socket", HANDSHAKE_TIMEOUT));
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => return Err(socket_error("accept on", &path)(e)),
        }
    };
    stream
        .set_nonblocking(false)
        .and_then(|()| stream.set_write_timeout(Some(IDLE_TIMEOUT)))
        .map_err(socket_error("configure", &path))?;

    let mut buffer: Box<LidarScan> = bytemuck::zeroed_box();
    let points = config.points;
    paced_send(config, &mut peer, |seq, peer| {
        fill_scan(&mut buffer, seq, points);
        buffer.trace.stamp(Stage::Source, monotonic_ns());
        let used = &bytemuck::bytes_of(&*buffer)[..buffer.used_len()];
        let deadline = Instant::now() + IDLE_TIMEOUT;
        frame::send_frame(stream.as_raw_fd(), used, deadline).map_err(|f| {
            match peer.check_alive("received every message") {
                Err(exited) => exited,
                Ok(()) => socket_error("write to", &path)(f.error),
            }
        })
    })?;
    peer.wait_success(EXIT_TIMEOUT, || Ok(()))?;
    drop(stream);
    let outcome = read_results(T, &out)?;
    if outcome.latencies.len() as u64 != args.messages {
        return Err(BenchError::Results {
            transport: T,
            path: out.clone(),
            reason: format!(
                "the peer measured {} of {} messages on a reliable stream",
                outcome.latencies.len(),
                args.messages
            ),
        });
    }
    outcome.histogram(T)
}

// ---------------------------------------------------------------------------------------
// Results exchanged through a file: magic, received, n, then n latencies, all u64 LE
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, PartialEq)]
struct PeerOutcome {
    /// Messages received, warm-up included.
    received: u64,
    /// Latencies of the measured messages, in nanoseconds.
    latencies: Vec<u64>,
}

impl PeerOutcome {
    fn to_bytes(&self) -> Vec<u8> {
        let mut bytes = Vec::with_capacity(24 + 8 * self.latencies.len());
        bytes.extend_from_slice(RESULT_MAGIC);
        bytes.extend_from_slice(&self.received.to_le_bytes());
        bytes.extend_from_slice(&(self.latencies.len() as u64).to_le_bytes());
        for l in &self.latencies {
            bytes.extend_from_slice(&l.to_le_bytes());
        }
        bytes
    }

    fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let words: Vec<u64> = bytes
            .get(8..)
            .filter(|_| bytes.starts_with(RESULT_MAGIC))
            .ok_or_else(|| format!("does not start with {:?}", "AEOSHOP1"))?
            .chunks(8)
            .map(|c| {
                c.try_into()
                    .map(u64::from_le_bytes)
                    .map_err(|_| format!("{} bytes is not a whole number of u64", bytes.len()))
            })
            .collect::<Result<_, _>>()?;
        let [received, n, latencies @ ..] = words.as_slice() else {
            return Err(format!("only {} bytes", bytes.len()));
        };
        if latencies.len() as u64 != *n {
            return Err(format!(
                "announces {n} latencies but holds {}",
                latencies.len()
            ));
        }
        Ok(Self {
            received: *received,
            latencies: latencies.to_vec(),
        })
    }

    fn histogram(&self, transport: Transport) -> Result<Histogram<u64>, BenchError> {
        if self.received == 0 || self.latencies.is_empty() {
            return Err(BenchError::NoMessages {
                transport,
                expected: self.received.max(1),
            });
        }
        let mut h = Histogram::<u64>::new_with_bounds(1, HISTOGRAM_MAX_NS, 3)
            .map_err(|e| BenchError::Config(format!("histogram: {e:?}")))?;
        for &l in &self.latencies {
            h.saturating_record(l);
        }
        Ok(h)
    }
}

fn read_results(transport: Transport, path: &Path) -> Result<PeerOutcome, BenchError> {
    let bad = |reason: String| BenchError::Results {
        transport,
        path: path.to_path_buf(),
        reason,
    };
    let bytes = fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    PeerOutcome::from_bytes(&bytes).map_err(bad)
}

fn read_peer_error(path: &Path) -> Option<String> {
    let bytes = fs::read(path).ok()?;
    let text = bytes.strip_prefix(ERROR_MAGIC.as_slice())?;
    Some(String::from_utf8_lossy(text).into_owned())
}

/// Writes `bytes` to `path` through a temporary file, so that a reader never sees half.
fn write_atomically(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    fs::write(&tmp, bytes)?;
    fs::rename(&tmp, path)
}

// ---------------------------------------------------------------------------------------
// The peer (subscriber) side
// ---------------------------------------------------------------------------------------

/// The subscriber side, in the child process. `args` are exactly what [`run_hop_bench`]
/// passed to `spawn_peer`. Writes its latencies (or its error) to the results file named in
/// them and returns when the last message has come.
pub fn run_hop_peer(args: &[String]) -> Result<(), BenchError> {
    let args = PeerArgs::parse(args)?;
    let outcome = match args.transport {
        Transport::ZeroCopy => peer_zero_copy(&args),
        Transport::Socket => peer_socket(&args),
    };
    let written = match &outcome {
        Ok(outcome) => write_atomically(&args.out, &outcome.to_bytes()),
        Err(e) => {
            let mut bytes = ERROR_MAGIC.to_vec();
            bytes.extend_from_slice(e.to_string().as_bytes());
            write_atomically(&args.out, &bytes)
        }
    };
    let outcome = outcome?;
    written.map_err(|e| BenchError::Results {
        transport: args.transport,
        path: args.out.clone(),
        reason: format!("cannot write: {e}"),
    })?;
    tracing::debug!(
        "{} ({} wake): peer received {} messages, measured {}",
        args.transport,
        args.wake,
        outcome.received,
        outcome.latencies.len()
    );
    Ok(())
}

/// Checks and measures every message the peer receives.
struct Recorder<'a> {
    args: &'a PeerArgs,
    next_seq: u64,
    received: u64,
    latencies: Vec<u64>,
    done: bool,
}

impl<'a> Recorder<'a> {
    /// An error past the run's deadline; `true` (stop receiving) when messages came and
    /// then none for `IDLE_TIMEOUT`: the publisher is gone.
    fn out_of_time(
        &self,
        transport: Transport,
        now: Instant,
        deadline: Instant,
        last_message: Instant,
    ) -> Result<bool, BenchError> {
        if now >= deadline {
            return Err(BenchError::Timeout {
                transport,
                what: format!("receiving {} messages", self.args.total()),
                timeout: self.args.run_for,
            });
        }
        let idle = self.received > 0 && now - last_message > IDLE_TIMEOUT;
        if idle {
            tracing::warn!(
                "{transport}: no message for {IDLE_TIMEOUT:?} after seq {}; the publisher is gone",
                self.next_seq.saturating_sub(1)
            );
        }
        Ok(idle)
    }

    fn new(args: &'a PeerArgs) -> Self {
        Self {
            args,
            next_seq: 0,
            received: 0,
            latencies: Vec::with_capacity(args.messages as usize),
            done: false,
        }
    }

    /// Called as soon as the receive has handed over `scan`: reads the parts of it that
    /// [`check_scan`] checks, then stamps receipt.
    fn on_message(&mut self, scan: &LidarScan) -> Result<(), BenchError> {
        let seq = scan.trace.seq;
        let total = self.args.total();
        if seq >= total {
            // The publisher's end marker: everything has been sent.
            self.done = true;
            return Ok(());
        }
        // The reads happen before the stamp: `black_box` keeps the compiler from moving them
        // after it, and the vDSO clock read waits for earlier loads (on x86, lfence / rdtscp).
        let checked = std::hint::black_box(check_scan(scan, self.args.points));
        let now = monotonic_ns();
        let payload = |reason: String| BenchError::Payload {
            transport: self.args.transport,
            seq,
            reason,
        };
        if seq < self.next_seq {
            return Err(payload(format!(
                "came after seq {} (sequence went backwards)",
                self.next_seq - 1
            )));
        }
        if seq > self.next_seq {
            if self.args.transport == Transport::Socket {
                return Err(payload(format!(
                    "expected seq {} on a reliable stream",
                    self.next_seq
                )));
            }
            tracing::warn!(
                "{}: {} message(s) lost before seq {seq}",
                self.args.transport,
                seq - self.next_seq
            );
        }
        checked.map_err(payload)?;
        let sent = scan.trace.stamps_ns[Stage::Source as usize];
        self.next_seq = seq + 1;
        self.received += 1;
        if seq >= self.args.warmup {
            self.latencies.push(now.saturating_sub(sent));
        }
        if seq + 1 == total {
            self.done = true;
        }
        Ok(())
    }

    fn finish(self) -> PeerOutcome {
        PeerOutcome {
            received: self.received,
            latencies: self.latencies,
        }
    }
}

fn peer_zero_copy(args: &PeerArgs) -> Result<PeerOutcome, BenchError> {
    const T: Transport = Transport::ZeroCopy;
    let config = BusConfig {
        domain: args.domain.clone().unwrap_or_default(),
        delivery: Delivery::Realtime,
        iceoryx2_config: args.iceoryx2_config.clone(),
        ..BusConfig::default()
    };
    let bus = Bus::open(config, "bench_peer").map_err(bus_error(T, "cannot join the bus"))?;
    let subscriber = bus
        .subscriber::<LidarScan>()
        .map_err(bus_error(T, "cannot create the subscriber"))?;
    match args.wake {
        WakeMode::Event => zero_copy_event(args, &bus, &subscriber),
        WakeMode::Poll => zero_copy_poll(args, &bus, &subscriber),
    }
}

/// Sleeps in a waiter until the publisher's event, then drains.
fn zero_copy_event(
    args: &PeerArgs,
    bus: &Bus,
    subscriber: &Subscriber<LidarScan>,
) -> Result<PeerOutcome, BenchError> {
    const T: Transport = Transport::ZeroCopy;
    let deadline = Instant::now() + args.run_for;
    let waiter = bus
        .waiter()
        .map_err(bus_error(T, "cannot create the waiter"))?;
    let _attached = waiter
        .attach(subscriber)
        .map_err(bus_error(T, "cannot attach the subscriber"))?;

    let mut recorder = Recorder::new(args);
    let mut last_message = Instant::now();
    while !recorder.done {
        let now = Instant::now();
        if recorder.out_of_time(T, now, deadline, last_message)? {
            break;
        }
        let timeout = Duration::from_millis(100).min(deadline - now);
        if waiter
            .wait(timeout)
            .map_err(bus_error(T, "cannot wait for messages"))?
            == Wake::Stop
        {
            return Err(BenchError::Interrupted { transport: T });
        }
        let mut failed = None;
        let drained = subscriber
            .drain(|scan| {
                if failed.is_none() {
                    failed = recorder.on_message(scan).err();
                }
            })
            .map_err(bus_error(T, "cannot receive"))?;
        if let Some(e) = failed {
            return Err(e);
        }
        if drained > 0 {
            last_message = Instant::now();
        }
    }
    Ok(recorder.finish())
}

/// Spins on the subscriber's non-blocking receive: no waiter, no sleep.
fn zero_copy_poll(
    args: &PeerArgs,
    bus: &Bus,
    subscriber: &Subscriber<LidarScan>,
) -> Result<PeerOutcome, BenchError> {
    const T: Transport = Transport::ZeroCopy;
    let deadline = Instant::now() + args.run_for;
    let mut recorder = Recorder::new(args);
    let mut last_message = Instant::now();
    let mut idle_spins: u32 = 0;
    while !recorder.done {
        let mut failed = None;
        let received = subscriber
            .receive_one(|scan| failed = recorder.on_message(scan).err())
            .map_err(bus_error(T, "cannot receive"))?;
        if let Some(e) = failed {
            return Err(e);
        }
        if received {
            // After the stamp, so outside the hop: the publisher's wake-up events, which
            // nobody waits on here, are read so that they do not pile up.
            subscriber.clear_wakeups();
            last_message = Instant::now();
            idle_spins = 0;
            continue;
        }
        idle_spins = idle_spins.wrapping_add(1);
        if idle_spins.is_multiple_of(POLL_CHECK_EVERY) {
            let now = Instant::now();
            if recorder.out_of_time(T, now, deadline, last_message)? {
                break;
            }
            if bus.termination_requested() {
                return Err(BenchError::Interrupted { transport: T });
            }
        }
        std::hint::spin_loop();
    }
    Ok(recorder.finish())
}

fn peer_socket(args: &PeerArgs) -> Result<PeerOutcome, BenchError> {
    const T: Transport = Transport::Socket;
    let path = args.socket.clone().unwrap_or_default();
    let mut stream = UnixStream::connect(&path).map_err(socket_error("connect to", &path))?;
    match args.wake {
        WakeMode::Event => stream.set_read_timeout(Some(IDLE_TIMEOUT)),
        WakeMode::Poll => stream.set_nonblocking(true),
    }
    .map_err(socket_error("configure", &path))?;
    let mut buffer: Box<LidarScan> = bytemuck::zeroed_box();
    let mut recorder = Recorder::new(args);
    while !recorder.done {
        let bytes = bytemuck::bytes_of_mut(&mut *buffer);
        let read = match args.wake {
            WakeMode::Event => frame::read_frame(&mut stream, bytes),
            WakeMode::Poll => read_frame_polling(&mut stream, bytes, IDLE_TIMEOUT),
        };
        match read {
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                return Err(BenchError::Timeout {
                    transport: T,
                    what: format!("reading message seq {}", recorder.next_seq),
                    timeout: IDLE_TIMEOUT,
                });
            }
            Err(e) => {
                return Err(socket_error("read from", &path)(io::Error::new(
                    e.kind(),
                    format!("{e} (after {} messages)", recorder.received),
                )))
            }
        }
        recorder.on_message(&buffer)?;
    }
    Ok(recorder.finish())
}

/// [`frame::read_frame`] on a non-blocking stream: spins on `read` until the whole frame is
/// in `buffer`. `TimedOut` when no byte has come for `idle`.
fn read_frame_polling(
    stream: &mut UnixStream,
    buffer: &mut [u8],
    idle: Duration,
) -> io::Result<usize> {
    let mut h = [0u8; frame::HEADER_LEN];
    read_exact_polling(stream, &mut h, idle)?;
    let len = frame::parse_header(&h, buffer.len())
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
    read_exact_polling(stream, &mut buffer[..len], idle)?;
    Ok(len)
}

fn read_exact_polling(
    stream: &mut UnixStream,
    mut buf: &mut [u8],
    idle: Duration,
) -> io::Result<()> {
    let mut last_progress = Instant::now();
    let mut idle_spins: u32 = 0;
    while !buf.is_empty() {
        match stream.read(buf) {
            Ok(0) => return Err(io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => {
                buf = &mut buf[n..];
                idle_spins = 0;
                last_progress = Instant::now();
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                idle_spins = idle_spins.wrapping_add(1);
                if idle_spins.is_multiple_of(POLL_CHECK_EVERY) && last_progress.elapsed() > idle {
                    return Err(io::ErrorKind::TimedOut.into());
                }
                std::hint::spin_loop();
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peer_args_round_trip() {
        let config = HopBenchConfig::default();
        let mut args = PeerArgs::new(
            Transport::ZeroCopy,
            WakeMode::Event,
            &config,
            "/tmp/x.lat".into(),
        );
        args.domain = Some("bench1_0".into());
        args.iceoryx2_config = Some("/etc/iceoryx2.toml".into());
        assert_eq!(PeerArgs::parse(&args.to_args()).expect("parse"), args);
        let mut args = PeerArgs::new(
            Transport::Socket,
            WakeMode::Poll,
            &config,
            "/tmp/y.lat".into(),
        );
        args.socket = Some("/tmp/s.sock".into());
        assert_eq!(PeerArgs::parse(&args.to_args()).expect("parse"), args);
    }

    #[test]
    fn wake_selections_parse_and_unknown_ones_are_named() {
        assert_eq!(
            WakeMode::parse_selection("both").expect("both"),
            vec![WakeMode::Event, WakeMode::Poll]
        );
        assert_eq!(
            WakeMode::parse_selection("poll").expect("poll"),
            vec![WakeMode::Poll]
        );
        let err = WakeMode::parse_selection("yell").expect_err("refused");
        assert!(err.to_string().contains("yell"), "{err}");
    }

    #[test]
    fn a_polling_socket_read_gets_a_frame_sent_in_pieces() {
        let (a, mut b) = UnixStream::pair().expect("pair");
        let still_open = a.try_clone().expect("clone");
        b.set_nonblocking(true).expect("nonblocking");
        let mut scan: Box<LidarScan> = bytemuck::zeroed_box();
        fill_scan(&mut scan, 7, SCAN_MAX_POINTS);
        scan.trace.stamp(Stage::Source, 1);
        let sent = bytemuck::bytes_of(&*scan).to_vec();
        let sender = std::thread::spawn(move || {
            let deadline = Instant::now() + Duration::from_secs(10);
            frame::send_frame(a.as_raw_fd(), &sent, deadline).map_err(|f| f.error.kind())
        });
        let mut got: Box<LidarScan> = bytemuck::zeroed_box();
        let len = read_frame_polling(
            &mut b,
            bytemuck::bytes_of_mut(&mut *got),
            Duration::from_secs(10),
        )
        .expect("read");
        assert_eq!(sender.join().expect("sender"), Ok(()));
        assert_eq!(len, size_of::<LidarScan>());
        assert!(*got == *scan);
        check_scan(&got, SCAN_MAX_POINTS).expect("valid");
        // Nothing more is coming: a short idle limit ends the spin.
        let err = read_frame_polling(
            &mut b,
            bytemuck::bytes_of_mut(&mut *got),
            Duration::from_millis(20),
        )
        .expect_err("nothing sent");
        assert_eq!(err.kind(), io::ErrorKind::TimedOut);
        // The sender gone: the end of the stream, not a spin forever.
        drop(still_open);
        let err = read_frame_polling(
            &mut b,
            bytemuck::bytes_of_mut(&mut *got),
            Duration::from_secs(10),
        )
        .expect_err("closed");
        assert_eq!(err.kind(), io::ErrorKind::UnexpectedEof);
    }

    #[test]
    fn bad_peer_args_are_named() {
        let err = PeerArgs::parse(&["carrier-pigeon".into()]).expect_err("refused");
        assert!(err.to_string().contains("carrier-pigeon"), "{err}");
        let args: Vec<String> = ["socket", "--messages", "3", "--points", "10"]
            .map(String::from)
            .to_vec();
        let err = PeerArgs::parse(&args).expect_err("refused");
        assert!(err.to_string().contains("--run-for-ms"), "{err}");
    }

    #[test]
    fn results_round_trip_and_truncation_is_refused() {
        let outcome = PeerOutcome {
            received: 7,
            latencies: vec![1, 20_000, 3],
        };
        let bytes = outcome.to_bytes();
        assert_eq!(PeerOutcome::from_bytes(&bytes).expect("parse"), outcome);
        assert!(PeerOutcome::from_bytes(&bytes[..bytes.len() - 8]).is_err());
        assert!(PeerOutcome::from_bytes(&bytes[..bytes.len() - 3]).is_err());
        assert!(PeerOutcome::from_bytes(b"AEOSERR1boom").is_err());
    }

    #[test]
    fn a_filled_scan_passes_its_check_and_a_stale_one_does_not() {
        let mut scan: Box<LidarScan> = bytemuck::zeroed_box();
        fill_scan(&mut scan, 42, SCAN_MAX_POINTS);
        assert!(check_scan(&scan, SCAN_MAX_POINTS).is_err(), "no stamp yet");
        scan.trace.stamp(Stage::Source, 1);
        check_scan(&scan, SCAN_MAX_POINTS).expect("valid");
        scan.trace.seq = 43;
        assert!(check_scan(&scan, SCAN_MAX_POINTS).is_err());
        scan.trace.seq = 42;
        scan.points[0].y = 41.0;
        assert!(
            check_scan(&scan, SCAN_MAX_POINTS).is_err(),
            "stale first point"
        );
        scan.points[0].y = 42.0;
        check_scan(&scan, SCAN_MAX_POINTS).expect("valid again");
        assert!(check_scan(&scan, 100).is_err());
    }

    #[test]
    fn summary_is_in_microseconds_with_a_tenth_of_resolution() {
        let mut h = Histogram::<u64>::new_with_bounds(1, HISTOGRAM_MAX_NS, 3).expect("h");
        for ns in [10_000u64, 20_000, 30_000, 40_000] {
            h.record(ns).expect("record");
        }
        let s = LatencySummary::from_histogram(&h);
        assert_eq!(s.n, 4);
        assert_eq!(s.min_us, 10.0);
        assert_eq!(s.p50_us, 20.0);
        assert_eq!(s.max_us, 40.0);
        assert_eq!(s.mean_us, 25.0);
        let mode = |wake| WakeReport {
            wake,
            zero_copy: s.clone(),
            copy: s.clone(),
            zero_copy_lost: 0,
            p50_ratio: 1.0,
            p99_ratio: 1.0,
        };
        let report = HopReport {
            payload_bytes: size_of::<LidarScan>(),
            points: SCAN_MAX_POINTS,
            period_us: 2000.0,
            receiver_reads: RECEIVER_READS.to_string(),
            modes: vec![mode(WakeMode::Event), mode(WakeMode::Poll)],
        };
        let md = report.to_markdown();
        assert!(
            md.contains("| transport | wake | n | p50 | p90 | p99 | p99.9 | max |"),
            "{md}"
        );
        assert!(
            md.contains("| copy (Unix socket) | event | 4 | 20.0 |"),
            "{md}"
        );
        assert!(
            md.contains("| zero-copy (aeos-bus, iceoryx2) | poll | 4 | 20.0 |"),
            "{md}"
        );
        assert!(
            md.contains("copy / zero-copy, event: p50 x1.0, p99 x1.0"),
            "{md}"
        );
        assert!(
            md.contains("copy / zero-copy, poll: p50 x1.0, p99 x1.0"),
            "{md}"
        );
        assert!(md.contains("keeps one core busy"), "{md}");
        assert!(md.contains("first and the last used point"), "{md}");
        assert!(report.mode(WakeMode::Poll).is_some());
    }
}
