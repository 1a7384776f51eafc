//! The one process runner for a [`StageCore`]: subscribes to its input and side inputs,
//! wakes on the input, takes the side inputs in before each input message, loans the
//! output, steps the core straight into shared memory, sends, and reports its status.

use std::time::Duration;

use aeos_bus::{Bus, BusError, ServiceCounters, StatusReporter, Subscriber};
use aeos_types::{Accepts, Message, MonotonicClock, StageCore};

use crate::services::error_log::ErrorLog;
use crate::services::stop_or_report;

/// The side inputs of a stage `S`: a tuple of message types, each of which `S` accepts.
pub trait SideInputs<S> {
    type Subscribers;
    fn subscribe(bus: &Bus) -> Result<Self::Subscribers, BusError>;
    /// Everything waiting on each side input, into the stage.
    fn drain(subscribers: &Self::Subscribers, stage: &mut S) -> Result<(), BusError>;
    /// Messages received and sequence gaps over all side inputs.
    fn counts(subscribers: &Self::Subscribers) -> (u64, u64);
}

impl<S> SideInputs<S> for () {
    type Subscribers = ();
    fn subscribe(_: &Bus) -> Result<(), BusError> {
        Ok(())
    }
    fn drain(_: &(), _: &mut S) -> Result<(), BusError> {
        Ok(())
    }
    fn counts(_: &()) -> (u64, u64) {
        (0, 0)
    }
}

macro_rules! side_inputs {
    ($($t:ident $i:tt),+) => {
        impl<S, $($t: Message),+> SideInputs<S> for ($($t,)+)
        where
            S: $(Accepts<$t> +)+,
        {
            type Subscribers = ($(Subscriber<$t>,)+);
            fn subscribe(bus: &Bus) -> Result<Self::Subscribers, BusError> {
                Ok(($(bus.subscriber::<$t>()?,)+))
            }
            fn drain(subscribers: &Self::Subscribers, stage: &mut S) -> Result<(), BusError> {
                $(subscribers.$i.drain(|m| Accepts::<$t>::accept(stage, m))?;)+
                Ok(())
            }
            fn counts(subscribers: &Self::Subscribers) -> (u64, u64) {
                let (mut received, mut gaps) = (0, 0);
                $(
                    let stats = subscribers.$i.stats();
                    received += stats.received;
                    gaps += stats.gaps;
                )+
                (received, gaps)
            }
        }
    };
}

side_inputs!(A 0);
side_inputs!(A 0, B 1);
side_inputs!(A 0, B 1, C 2);

/// Runs `stage` as this process until the bus says stop.
pub fn run<S, Sides>(bus: &Bus, mut stage: S) -> anyhow::Result<()>
where
    S: StageCore,
    Sides: SideInputs<S>,
{
    let input = bus.subscriber::<S::Input>()?;
    let sides = Sides::subscribe(bus)?;
    let mut output = bus.publisher::<S::Output>()?;
    let mut errors = ErrorLog::default();
    let waiter = bus.waiter()?;
    let _attached = [waiter.attach(&input)?];
    let mut status = StatusReporter::new(bus, S::NAME, Duration::from_secs(1))?;
    tracing::info!("{}: running", S::NAME);
    let mut failure: Option<BusError> = None;
    loop {
        let wake = waiter.wait(Duration::from_millis(100))?;
        Sides::drain(&sides, &mut stage)?;
        input.clear_wakeups();
        while input.receive_one(|message| {
            if let Err(e) = Sides::drain(&sides, &mut stage) {
                failure.get_or_insert(e);
            }
            let sent = output.loan_zeroed().and_then(|mut out| {
                match stage.step(message, &mut out, &MonotonicClock) {
                    Ok(()) => out.send().map(|_| ()),
                    Err(e) => {
                        errors.report(S::Input::TOPIC, &e);
                        Ok(())
                    }
                }
            });
            if let Err(e) = sent {
                failure.get_or_insert(e);
            }
        })? {
            if let Some(e) = failure.take() {
                return Err(e.into());
            }
        }
        let (side_received, side_gaps) = Sides::counts(&sides);
        let (i, o) = (input.stats(), output.stats());
        let counters = ServiceCounters {
            messages_in: i.received + side_received,
            messages_out: o.sent,
            drops: o.dropped,
            sequence_gaps: i.gaps + side_gaps,
            input_errors: errors.count(),
        };
        if stop_or_report(wake, &mut status, &counters, S::NAME, || {
            format!("{} {} out", o.sent, S::Output::TOPIC)
        }) {
            return Ok(());
        }
    }
}
