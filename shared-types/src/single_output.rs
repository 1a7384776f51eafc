//! Every [`StageCore`] is a [`PipelineStage`]: its input wakes it, its side inputs come after
//! it in `Inputs`, and its turn takes each input message in order, taking in what is waiting
//! on the side inputs first, and steps it into one zeroed output.

use crate::ports::{InputErrors, Outbox, Topics};
use crate::stage_core::{Accepts, Inboxes, Outboxes, PipelineStage, StageCore};
use crate::{Clock, Message};

/// The side inputs of a stage `S`: a tuple of message types, each of which `S` accepts.
pub trait SideInputSet<S: StageCore + ?Sized> {
    /// `S::Input` followed by the side inputs.
    type WithInput: Topics;

    fn turn(
        stage: &mut S,
        inputs: <Self::WithInput as Topics>::Inboxes<'_>,
        output: &mut dyn Outbox<S::Output>,
        clock: &dyn Clock,
        errors: &mut dyn InputErrors,
    );
}

impl<S: StageCore> PipelineStage for S {
    const NAME: &'static str = <S as StageCore>::NAME;
    type Inputs = <S::SideInputs as SideInputSet<S>>::WithInput;
    type Outputs = (S::Output,);
    const WAKING_INPUTS: usize = 1 + S::WAKING_SIDE_INPUTS;

    fn turn(
        &mut self,
        inputs: Inboxes<'_, Self>,
        (output,): Outboxes<'_, Self>,
        clock: &dyn Clock,
        errors: &mut dyn InputErrors,
    ) {
        <S::SideInputs as SideInputSet<S>>::turn(self, inputs, output, clock, errors);
    }
}

/// One input message into one zeroed output; a step's error is the input's bad input.
fn step_into<S: StageCore + ?Sized>(
    stage: &mut S,
    input: &S::Input,
    output: &mut dyn Outbox<S::Output>,
    clock: &dyn Clock,
    errors: &mut dyn InputErrors,
) {
    output.send_with(&mut |out| match stage.step(input, out, clock) {
        Ok(()) => true,
        Err(e) => {
            errors.report(S::Input::TOPIC, &e);
            false
        }
    });
}

macro_rules! side_inputs {
    ($($t:ident $side:ident),*) => {
        impl<S, $($t: Message),*> SideInputSet<S> for ($($t,)*)
        where
            S: StageCore + ?Sized $(+ Accepts<$t>)*,
        {
            type WithInput = (S::Input, $($t,)*);

            fn turn(
                stage: &mut S,
                (input, $($side,)*): <Self::WithInput as Topics>::Inboxes<'_>,
                output: &mut dyn Outbox<S::Output>,
                clock: &dyn Clock,
                errors: &mut dyn InputErrors,
            ) {
                $($side.drain(&mut |m| Accepts::<$t>::accept(stage, m));)*
                input.clear_wakeups();
                while input.take_one(&mut |message| {
                    $($side.drain(&mut |m| Accepts::<$t>::accept(stage, m));)*
                    step_into(stage, message, output, clock, errors);
                }) {}
            }
        }
    };
}

side_inputs!();
side_inputs!(A a);
side_inputs!(A a, B b);
side_inputs!(A a, B b, C c);
