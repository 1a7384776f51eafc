//! Per-stage latency from the `Trace` of motor commands, in HdrHistograms (microseconds).

use std::collections::BTreeMap;

use aeos_types::{MotorCommand, Stage};
use hdrhistogram::Histogram;
use serde::Serialize;

/// Latency percentiles of one stage, microseconds.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct LatencyUs {
    pub n: u64,
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub max: u64,
}

/// Stages in chain order, each measured from the stage before it.
pub const CHAIN: [Stage; 6] = [
    Stage::Source,
    Stage::Ingest,
    Stage::Lio,
    Stage::Panorama,
    Stage::Uncertainty,
    Stage::Controller,
];

/// The end-to-end name: the scan's last packet published -> the motor command published.
pub const END_TO_END: &str = "scan_to_command";

const MAX_US: u64 = 60_000_000;

/// Histograms per stage and end to end.
pub struct StageLatencies {
    histograms: BTreeMap<&'static str, Histogram<u64>>,
    /// With `Some(interval)`, each value is also back-filled as HdrHistogram's coordinated
    /// omission correction does, against the expected interval between commands.
    expected_interval_us: Option<u64>,
    /// Commands whose end-to-end latency exceeded the deadline, if one is set.
    pub late: u64,
    deadline_us: Option<u64>,
}

impl StageLatencies {
    pub fn new(expected_interval_us: Option<u64>, deadline_us: Option<u64>) -> Self {
        Self {
            histograms: BTreeMap::new(),
            expected_interval_us,
            late: 0,
            deadline_us,
        }
    }

    pub fn record(&mut self, name: &'static str, ns: u64) {
        let interval = self.expected_interval_us;
        #[allow(clippy::expect_used, reason = "constant, valid bounds")]
        let h = self.histograms.entry(name).or_insert_with(|| {
            Histogram::new_with_bounds(1, MAX_US, 3).expect("constant bounds are valid")
        });
        let us = (ns / 1000).clamp(1, MAX_US);
        let _ = match interval {
            Some(interval) => h.record_correct(us, interval),
            None => h.record(us),
        };
    }

    pub fn add(&mut self, command: &MotorCommand) {
        let stamps = CHAIN.map(|stage| command.trace.stamp_of(stage));
        for (pair, stage) in stamps.windows(2).zip(&CHAIN[1..]) {
            if let (Some(a), Some(b)) = (pair[0], pair[1]) {
                self.record(stage.name(), b.saturating_sub(a));
            }
        }
        if let (Some(a), Some(b)) = (stamps[0], stamps[CHAIN.len() - 1]) {
            let ns = b.saturating_sub(a);
            self.record(END_TO_END, ns);
            if self.deadline_us.is_some_and(|d| ns / 1000 > d) {
                self.late += 1;
            }
        }
    }

    pub fn summary(&self) -> BTreeMap<String, LatencyUs> {
        self.histograms
            .iter()
            .map(|(name, h)| {
                (
                    name.to_string(),
                    LatencyUs {
                        n: h.len(),
                        p50: h.value_at_quantile(0.5),
                        p90: h.value_at_quantile(0.9),
                        p99: h.value_at_quantile(0.99),
                        p999: h.value_at_quantile(0.999),
                        max: h.max(),
                    },
                )
            })
            .collect()
    }
}
