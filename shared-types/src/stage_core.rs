//! The one shape of a pipeline stage: a core that turns each message of its input into one
//! message of its output, written into a buffer the caller provides (a loan of shared
//! memory in a process, a box in lockstep), with the clock injected. Side inputs are the
//! topics a stage keeps the newest of, or accumulates, between its inputs. One generic
//! runner turns any such stage into a process; the lockstep chain calls the same `step`.

use crate::{Clock, Message};

pub trait StageCore {
    /// The stage's name in logs and status lines (`panorama`).
    const NAME: &'static str;
    /// The message whose every arrival produces one output.
    type Input: Message;
    type Output: Message;
    /// Why an input gave no output (logged as bad input; the stage goes on).
    type Error: std::fmt::Display;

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
