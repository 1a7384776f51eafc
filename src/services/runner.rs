//! The one process runner for a [`PipelineStage`]: subscribes to its inputs and publishes
//! its outputs, wakes on its waking inputs, lets the stage take a turn at the inputs with
//! outputs written straight into zeroed loans of shared memory, and reports its status. At
//! stop the stage finishes, the final status goes out, and the publishers linger.

use std::time::Duration;

use aeos_bus::{Bus, ServiceCounters, StatusReporter, Wake};
use aeos_types::{MonotonicClock, PipelineStage};

use crate::services::bus_ports::{Failure, InputTopics, OutputTopics};
use crate::services::error_log::ErrorLog;
use crate::services::stop_or_report;

/// Runs `stage` as this process until the bus says stop.
pub fn run<S>(bus: &Bus, mut stage: S) -> anyhow::Result<()>
where
    S: PipelineStage,
    S::Inputs: InputTopics,
    S::Outputs: OutputTopics,
{
    let inputs = S::Inputs::subscribe(bus, S::WAKING_INPUTS)?;
    let mut outputs = S::Outputs::publishers(bus)?;
    let mut errors = ErrorLog::default();
    let waiter = bus.waiter()?;
    let _attached = S::Inputs::attach(&waiter, &inputs, S::WAKING_INPUTS)?;
    let mut status = StatusReporter::new(bus, S::NAME, Duration::from_secs(1))?;
    let clock = MonotonicClock;
    let failure = Failure::default();
    tracing::info!("{}: running", S::NAME);
    loop {
        let wake = waiter.wait(Duration::from_millis(100))?;
        S::Inputs::with_inboxes(&inputs, &failure, |inboxes| {
            S::Outputs::with_outboxes(&mut outputs, &failure, |outboxes| {
                stage.turn(inboxes, outboxes, &clock, &mut errors);
            });
        });
        if let Some(e) = failure.take() {
            return Err(e.into());
        }
        S::Outputs::with_outboxes(&mut outputs, &failure, |outboxes| {
            if wake == Wake::Stop {
                stage.finish(outboxes, &clock);
            } else {
                stage.after_turn(outboxes, &clock);
            }
        });
        if let Some(e) = failure.take() {
            return Err(e.into());
        }
        let (received, gaps) = S::Inputs::counts(&inputs, S::GAP_COUNTED_INPUTS);
        let (sent, dropped) = S::Outputs::counts(&outputs);
        let counters = ServiceCounters {
            messages_in: received,
            messages_out: sent,
            drops: dropped,
            sequence_gaps: gaps,
            input_errors: errors.count(),
        };
        if stop_or_report(wake, &mut status, &counters, S::NAME, || {
            S::Outputs::summary(&outputs)
        }) {
            return Ok(());
        }
    }
}
