use std::time::Duration;

use aeos_types::Message;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::error::reason;
use crate::{BusError, Subscriber};

/// Why [`Waiter::wait`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Some attached subscriber has new data (drain them all).
    Events,
    /// The timeout passed with nothing new.
    Timeout,
    /// SIGINT or SIGTERM: stop gracefully.
    Stop,
}

/// Sleeps until an attached subscriber has data, a timeout passes, or a stop signal comes.
pub struct Waiter {
    waitset: WaitSet<ipc::Service>,
}

/// Keeps a subscriber attached to a [`Waiter`] while it lives.
pub struct Attachment<'a> {
    _guard: WaitSetGuard<'a, 'a, ipc::Service>,
}

impl Waiter {
    pub(crate) fn create() -> Result<Self, BusError> {
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| BusError::Wait { reason: reason(e) })?;
        Ok(Self { waitset })
    }

    pub fn attach<'a, T: Message>(
        &'a self,
        subscriber: &'a Subscriber<T>,
    ) -> Result<Attachment<'a>, BusError> {
        let guard = self
            .waitset
            .attach_notification(subscriber.listener())
            .map_err(|e| BusError::Wait {
                reason: format!("cannot attach {}: {e:?}", T::TOPIC),
            })?;
        Ok(Attachment { _guard: guard })
    }

    /// Blocks until events, `timeout`, or a stop signal.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, BusError> {
        let mut woke = false;
        let result = if self.waitset.is_empty() {
            std::thread::sleep(timeout);
            Ok(WaitSetRunResult::AllEventsHandled)
        } else {
            self.waitset.wait_and_process_once_with_timeout(
                |_| {
                    woke = true;
                    CallbackProgression::Continue
                },
                timeout,
            )
        };
        match result.map_err(|e| BusError::Wait { reason: reason(e) })? {
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt => Ok(Wake::Stop),
            _ if woke => Ok(Wake::Events),
            _ => Ok(Wake::Timeout),
        }
    }
}
