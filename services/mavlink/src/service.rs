//! `aeos service mavlink`: `lio/odometry` from the bus to the autopilot, one ODOMETRY per
//! message, a heartbeat once a second, the autopilot heard on the link's own thread.

use std::time::Duration;

use aeos_bus::{Bus, ServiceCounters, StatusReporter, Wake};
use aeos_types::Odometry;

use crate::{MavlinkError, MavlinkLink, MavlinkServiceConfig};

/// The service's name on `aeos/status`.
pub const NAME: &str = "mavlink";

/// The longest the loop sleeps: the link's housekeeping (liveness, TIMESYNC) runs at
/// least this often.
const MAX_WAIT: Duration = Duration::from_millis(100);

/// Runs the service until SIGINT/SIGTERM.
pub fn run(bus: &Bus, config: MavlinkServiceConfig) -> Result<(), MavlinkError> {
    let mut link = MavlinkLink::open(config)?;
    let odometry = bus.subscriber::<Odometry>()?;
    let waiter = bus.waiter()?;
    let _attached = waiter.attach(&odometry)?;
    let mut status = StatusReporter::new(bus, NAME, Duration::from_secs(1))?;
    let mut input_errors = 0u64;
    tracing::info!("{NAME}: running");
    let mut wait = Duration::ZERO;
    loop {
        let wake = waiter.wait(wait.min(MAX_WAIT))?;
        let mut failure = None;
        odometry.drain(|message| {
            if failure.is_some() {
                return;
            }
            if let Err(e) = link.send_odometry(message) {
                input_errors += 1;
                failure = Some(e);
            }
        })?;
        if let Some(e) = failure {
            return Err(e);
        }
        wait = link.poll()?;
        let link_counters = link.counters();
        let stats = odometry.stats();
        let counters = ServiceCounters {
            messages_in: stats.received + link_counters.messages_received,
            messages_out: link_counters.odometry_sent
                + link_counters.heartbeats_sent
                + link_counters.timesync_requests_sent,
            drops: link_counters.send_failures,
            sequence_gaps: stats.gaps,
            input_errors,
        };
        if wake == Wake::Stop || bus.termination_requested() {
            status.report(&counters);
            tracing::info!(
                "{NAME}: stopped ({} ODOMETRY, {} heartbeats sent; {} messages from the link)",
                link_counters.odometry_sent,
                link_counters.heartbeats_sent,
                link_counters.messages_received
            );
            return Ok(());
        }
        status.maybe_report(&counters);
    }
}
