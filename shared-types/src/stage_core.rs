//! The one shape of a pipeline stage. A [`PipelineStage`] names the topics it takes and
//! gives and, on each wake-up, takes turns at its inputs in an order of its own, writing its
//! outputs into buffers the caller provides (a zeroed loan of shared memory in a process, a
//! buffer in lockstep), with the clock injected. One generic runner turns any such stage
//! into a process; lockstep calls the same stage code message by message.
//!
//! Most stages turn each message of one input into one message of one output: they are a
//! [`StageCore`] and are a `PipelineStage` through it (see `single_output`). Their side
//! inputs are the topics they keep the newest of, or accumulate, between their inputs.

use crate::ports::{InputErrors, Topics};
use crate::single_output::SideInputSet;
use crate::{Clock, Message};

/// What a stage's turn is handed for its inputs and outputs.
pub type Inboxes<'a, S> = <<S as PipelineStage>::Inputs as Topics>::Inboxes<'a>;
pub type Outboxes<'a, S> = <<S as PipelineStage>::Outputs as Topics>::Outboxes<'a>;

pub trait PipelineStage {
    /// The stage's name in logs and status lines (`lio`).
    const NAME: &'static str;
    /// The topics it takes, as a tuple of messages (`(LidarScan, Imu)`).
    type Inputs: Topics;
    /// The topics it gives (`(RegisteredScan, Odometry)`).
    type Outputs: Topics;
    /// How many of `Inputs`, from the first, wake the stage; the others are taken when it
    /// is awake anyway.
    const WAKING_INPUTS: usize = usize::MAX;
    /// How many of `Inputs`, from the first, have their sequence gaps counted in the
    /// stage's status (the others' gaps are another stage's to count).
    const GAP_COUNTED_INPUTS: usize = usize::MAX;

    /// One wake-up's work: takes what is waiting on the inputs, in the stage's order, and
    /// writes what it gives. Work after an output's `send_with` returns is off that
    /// output's latency.
    fn turn(
        &mut self,
        inputs: Inboxes<'_, Self>,
        outputs: Outboxes<'_, Self>,
        clock: &dyn Clock,
        errors: &mut dyn InputErrors,
    );

    /// After each turn but the last: work that time, not a message, is due for.
    fn after_turn(&mut self, _outputs: Outboxes<'_, Self>, _clock: &dyn Clock) {}

    /// After the last turn, at stop: what the stage still holds goes out.
    fn finish(&mut self, _outputs: Outboxes<'_, Self>, _clock: &dyn Clock) {}
}

/// A stage that turns each message of its input into one message of its output.
pub trait StageCore {
    /// The stage's name in logs and status lines (`panorama`).
    const NAME: &'static str;
    /// The message whose every arrival produces one output.
    type Input: Message;
    type Output: Message;
    /// The topics it [`Accepts`] before each input, as a tuple of messages (`()` for none).
    type SideInputs: SideInputSet<Self>;
    /// Why an input gave no output (logged as bad input; the stage goes on).
    type Error: std::fmt::Display;
    /// How many of `SideInputs`, from the first, also wake the stage in a process, so that
    /// it takes them in when they come and not at its next input, whose latency they would
    /// otherwise add to.
    const WAKING_SIDE_INPUTS: usize = 0;

    /// Writes the output for `input` into `out` (zeroed by the caller): payload, trace
    /// derived from the input, and this stage's stamp from `clock`.
    fn step(
        &mut self,
        input: &Self::Input,
        out: &mut Self::Output,
        clock: &dyn Clock,
    ) -> Result<(), Self::Error>;
}

/// A side input of a stage: taken in before each of the stage's inputs.
pub trait Accepts<T: Message> {
    fn accept(&mut self, message: &T);
}
