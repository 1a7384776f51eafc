//! What the peer does with every message: check it, then stamp its receipt.

use std::time::Instant;

use aeos_bus::monotonic_ns;
use aeos_types::{LidarScan, Stage};

use super::payload::check_scan;
use super::peer_args::PeerArgs;
use super::results::PeerOutcome;
use super::{BenchError, Transport, IDLE_TIMEOUT};

/// Checks and measures every message the peer receives.
pub(super) struct Recorder<'a> {
    args: &'a PeerArgs,
    next_seq: u64,
    received: u64,
    latencies: Vec<u64>,
    done: bool,
}

impl<'a> Recorder<'a> {
    /// An error past the run's deadline; `true` (stop receiving) when messages came and
    /// then none for `IDLE_TIMEOUT`: the publisher is gone.
    pub(super) fn out_of_time(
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

    pub(super) fn new(args: &'a PeerArgs) -> Self {
        Self {
            args,
            next_seq: 0,
            received: 0,
            latencies: Vec::with_capacity(args.messages as usize),
            done: false,
        }
    }

    /// Called as soon as the receive has handed over `scan`: reads the parts of it that
    /// [`check_scan`](super::payload::check_scan) checks, then stamps receipt.
    pub(super) fn on_message(&mut self, scan: &LidarScan) -> Result<(), BenchError> {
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

    /// Whether the last message (or the publisher's end marker) has come.
    pub(super) fn is_done(&self) -> bool {
        self.done
    }

    /// The sequence number expected next.
    pub(super) fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// Messages received so far, warm-up included.
    pub(super) fn received(&self) -> u64 {
        self.received
    }

    pub(super) fn finish(self) -> PeerOutcome {
        PeerOutcome {
            received: self.received,
            latencies: self.latencies,
        }
    }
}
