//! Where an evaluation's time goes: each stage's cost per scan from the motor commands'
//! traces, and the whole control period (simulator included), over every flight flown.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Duration;

use aeos_types::MotorCommand;

use crate::commands::latency_stats::{LatencyUs, StageLatencies};

/// The name of the whole control period: the simulator and every stage.
pub const PERIOD: &str = "control_period";
/// The simulator's share of it.
pub const SIM: &str = "sim";

pub struct Timing {
    latencies: Mutex<StageLatencies>,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            latencies: Mutex::new(StageLatencies::new(None, None)),
        }
    }
}

impl Timing {
    pub fn add_command(&self, command: &MotorCommand) {
        if let Ok(mut l) = self.latencies.lock() {
            l.add(command);
        }
    }

    pub fn add_period(&self, period: Duration, sim_ns: u64) {
        if let Ok(mut l) = self.latencies.lock() {
            l.record(PERIOD, period.as_nanos() as u64);
            l.record(SIM, sim_ns);
        }
    }

    /// Percentiles per stage in microseconds.
    pub fn summary(&self) -> BTreeMap<String, LatencyUs> {
        self.latencies
            .lock()
            .map(|l| l.summary())
            .unwrap_or_default()
    }
}
