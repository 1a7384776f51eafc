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
//! In every mode the peer reads, before it stamps receipt, what `check_scan` checks: the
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
//!
//! The parent side is [`run_hop_bench`] (`run`), with one file per transport for both of its
//! sides (`zero_copy`, `socket`); the peer side is [`run_hop_peer`] (`peer`), which parses
//! its arguments (`peer_args`) and records what it receives (`recorder`). The two processes
//! exchange the latencies through a file (`results`).

mod config;
mod error;
mod payload;
mod peer;
mod peer_args;
mod peer_process;
mod recorder;
mod remove_on_drop;
mod report;
mod results;
mod run;
mod socket;
mod zero_copy;

use std::time::Duration;

pub use config::{HopBenchConfig, Transport, WakeMode};
pub use error::BenchError;
pub use peer::run_hop_peer;
pub use report::{HopReport, LatencySummary, WakeReport, RECEIVER_READS};
pub use run::run_hop_bench;

/// Longest wait for the peer to subscribe (zero-copy) or connect (socket).
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);
/// The peer gives up when no message has come for this long after the first one (the
/// parent died), and the parent's socket writes give up after it (the peer is stuck).
const IDLE_TIMEOUT: Duration = Duration::from_secs(5);
/// Longest wait for the peer to exit (and write its results) after the last message.
const EXIT_TIMEOUT: Duration = Duration::from_secs(10);
/// Idle spins of a polling peer between two looks at the clock and the stop signal.
const POLL_CHECK_EVERY: u32 = 1024;
