//! Process shells. Every stage (ingest, LIO, panorama, uncertainty, controller) is an
//! `aeos_types::PipelineStage` implemented beside its core, and a line in `aeos service`'s
//! table for the one generic [`runner`], which puts the stage's inboxes and outboxes on the
//! bus ([`bus_ports`]). A stage's turn decides the order in which it takes its inputs (LIO
//! drains the IMU before each scan; ingest takes packets only so far ahead of the encoder)
//! and what it does after its outputs are sent (LIO grows its map). Only the simulator (a
//! source on a schedule) keeps a shell of its own.

pub mod bus_ports;
pub mod error_log;
pub mod lio_journal;
pub mod livox;
pub mod livox_sink;
pub mod runner;
pub mod sim;
pub mod sim_rotor_link;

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
