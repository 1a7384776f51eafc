//! What a stage sees of its topics: an [`Inbox`] per input, an [`Outbox`] per output. A
//! process backs them with iceoryx2 subscribers and zeroed loans; lockstep with buffers of
//! its own ([`InPlace`]), so that both run the same stage code.

use crate::Message;

/// One input of a stage: the messages waiting on its topic, oldest first.
pub trait Inbox<T: Message> {
    /// Hands the oldest waiting message to `take`; false when none is waiting (or the
    /// transport failed: the runner then stops after the turn).
    fn take_one(&mut self, take: &mut dyn FnMut(&T)) -> bool;

    /// Hands every waiting message to `take`, oldest first; returns how many.
    fn drain(&mut self, take: &mut dyn FnMut(&T)) -> usize {
        let mut count = 0;
        while self.take_one(take) {
            count += 1;
        }
        count
    }

    /// Before taking messages one by one: those waiting now no longer wake the stage, so
    /// that its next wake-up is for a message that comes after them.
    fn clear_wakeups(&mut self) {}
}

/// One output of a stage.
pub trait Outbox<T: Message> {
    /// Lends `write` a message with every byte zero (a loan of shared memory in a process, a
    /// buffer in lockstep) and sends it if `write` returns true. Returns whether it was
    /// sent; false also when the transport failed (the runner then stops after the turn).
    fn send_with(&mut self, write: &mut dyn FnMut(&mut T) -> bool) -> bool;
}

/// Where a stage reports an input it could not use; it goes on with the next.
pub trait InputErrors {
    fn report(&mut self, topic: &str, error: &dyn std::fmt::Display);
}

/// An output written into the caller's buffer (lockstep): zeroed before each message, as a
/// loan is, so that lockstep writes the bytes a process sends. "Sent" means written.
pub struct InPlace<'a, T>(pub &'a mut T);

impl<T: Message> Outbox<T> for InPlace<'_, T> {
    fn send_with(&mut self, write: &mut dyn FnMut(&mut T) -> bool) -> bool {
        // In place: a fresh zeroed `T` could be megabytes on the stack.
        bytemuck::bytes_of_mut(self.0).fill(0);
        write(self.0)
    }
}

/// A tuple of message types, the topics a stage takes or gives, and what the stage's turn
/// is handed for them: one `&mut dyn Inbox` or `&mut dyn Outbox` each, in the same order.
pub trait Topics {
    type Inboxes<'a>;
    type Outboxes<'a>;
}

macro_rules! topics {
    ($($t:ident),+) => {
        impl<$($t: Message),+> Topics for ($($t,)+) {
            type Inboxes<'a> = ($(&'a mut dyn Inbox<$t>,)+);
            type Outboxes<'a> = ($(&'a mut dyn Outbox<$t>,)+);
        }
    };
}

topics!(A);
topics!(A, B);
topics!(A, B, C);
topics!(A, B, C, D);
