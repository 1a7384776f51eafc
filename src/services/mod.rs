//! Process shells. A stage with one input and one output is a line in `aeos service`'s
//! table for the generic [`runner`]; ingest (three inputs, scans held back for encoder
//! coverage), LIO (two outputs, the map grown after they are sent) and the simulator (a
//! source on a schedule) keep shells of their own.

pub mod error_log;
pub mod ingest;
pub mod lio;
pub mod runner;
pub mod sim;

use std::time::Duration;

use aeos_bus::{ServiceCounters, StatusReporter, Wake};

/// Time a stage's publishers stay up after its last messages at shutdown, so that
/// subscribers that wake late still map its shared memory and take them.
pub const SHUTDOWN_LINGER: Duration = Duration::from_millis(300);

/// The end of a stage's loop turn: on `Stop` reports the final status, lingers and logs
/// `stopped (...)`, returning true; otherwise reports the status when it is due.
pub fn stop_or_report(
    wake: Wake,
    status: &mut StatusReporter,
    counters: &ServiceCounters,
    name: &str,
    what_went_out: impl FnOnce() -> String,
) -> bool {
    if wake == Wake::Stop {
        status.report(counters);
        std::thread::sleep(SHUTDOWN_LINGER);
        tracing::info!(
            "{name}: stopped ({}, {} bad inputs)",
            what_went_out(),
            counters.input_errors
        );
        return true;
    }
    status.maybe_report(counters);
    false
}
