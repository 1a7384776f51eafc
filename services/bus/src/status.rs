use std::time::Duration;

use aeos_types::{ServiceName32, ServiceStatus};

use crate::{monotonic_ns, Bus, BusError, Publisher};

/// Counters a service reports about itself.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServiceCounters {
    pub messages_in: u64,
    pub messages_out: u64,
    pub drops: u64,
    pub sequence_gaps: u64,
    pub input_errors: u64,
}

/// Publishes a service's [`ServiceStatus`] on `aeos/status`, at most once per period.
pub struct StatusReporter {
    publisher: Publisher<ServiceStatus>,
    name: ServiceName32,
    period_ns: u64,
    last_ns: u64,
}

impl StatusReporter {
    pub fn new(bus: &Bus, name: &str, period: Duration) -> Result<Self, BusError> {
        Ok(Self {
            publisher: bus.publisher::<ServiceStatus>()?,
            name: ServiceName32::new(name),
            period_ns: period.as_nanos() as u64,
            last_ns: 0,
        })
    }

    /// Publishes when a period has passed since the last report.
    pub fn maybe_report(&mut self, counters: &ServiceCounters) {
        let now = monotonic_ns();
        if now.saturating_sub(self.last_ns) >= self.period_ns {
            self.report(counters);
        }
    }

    /// Publishes now.
    pub fn report(&mut self, counters: &ServiceCounters) {
        let now = monotonic_ns();
        self.last_ns = now;
        let result = self.publisher.loan_zeroed().and_then(|mut status| {
            status.trace.origin_time_ns = now;
            status.name = self.name;
            status.pid = std::process::id();
            status.messages_in = counters.messages_in;
            status.messages_out = counters.messages_out;
            status.drops = counters.drops;
            status.sequence_gaps = counters.sequence_gaps;
            status.input_errors = counters.input_errors;
            status.send()
        });
        if let Err(e) = result {
            tracing::warn!("cannot publish status: {e}");
        }
    }
}
