//! The benchmark's results: percentiles per transport and wake mode, as JSON and Markdown.

use hdrhistogram::Histogram;

use super::{Transport, WakeMode};

/// What the receiver reads of every message before it stamps receipt, as the report says it.
pub const RECEIVER_READS: &str = "the receiver stamps receipt only after reading seq, Source \
    stamp and len in the 128-byte header and the seq tag of the first and the last used point \
    (4 of 9,002 cache lines; zero-copy reads them in the publisher's shared memory, copy in \
    its own buffer once the whole frame is in)";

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

#[cfg(test)]
mod tests {
    use aeos_types::{LidarScan, SCAN_MAX_POINTS};

    use super::*;
    use crate::transport::results::HISTOGRAM_MAX_NS;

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
