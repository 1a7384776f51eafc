use std::ops::{Deref, DerefMut};
use std::time::Duration;

use aeos_types::Message;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::BackpressureAction;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut::SampleMut;

use crate::error::reason;
use crate::node::{EventFactory, PubSubFactory};
use crate::{BusConfig, BusError, Delivery};

/// What a publisher has done so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PublisherStats {
    pub sent: u64,
    /// Deliveries given up because a subscriber's buffer stayed full.
    pub dropped: u64,
}

/// Publishes `T` on its topic and wakes the subscribers.
pub struct Publisher<T: Message> {
    port: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    service: PubSubFactory<T>,
    sent: u64,
    dropped: u64,
}

/// A zeroed message in shared memory, to be written in place and sent.
pub struct Loan<'a, T: Message> {
    sample: SampleMut<ipc::Service, T, ()>,
    publisher: &'a mut Publisher<T>,
}

impl<T: Message> Publisher<T> {
    pub(crate) fn create(
        service: PubSubFactory<T>,
        events: EventFactory,
        config: &BusConfig,
    ) -> Result<Self, BusError> {
        let max_block = match config.delivery {
            Delivery::Realtime => Duration::ZERO,
            Delivery::Lossless => config.max_block,
        };
        let port = service
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info| {
                if info.elapsed_time < max_block {
                    BackpressureAction::Retry
                } else {
                    BackpressureAction::DiscardData
                }
            })
            .create()
            .map_err(|e| port_error::<T>("publisher", e))?;
        let notifier = events
            .notifier_builder()
            .create()
            .map_err(|e| port_error::<T>("notifier", e))?;
        Ok(Self {
            port,
            notifier,
            service,
            sent: 0,
            dropped: 0,
        })
    }

    /// A message in shared memory with every byte zero.
    pub fn loan_zeroed(&mut self) -> Result<Loan<'_, T>, BusError> {
        let mut sample = self.port.loan_uninit().map_err(|e| BusError::Loan {
            topic: T::TOPIC.to_string(),
            reason: reason(e),
        })?;
        // SAFETY: T is Pod, so all-zero bytes are a valid T.
        let sample = unsafe {
            core::ptr::write_bytes(sample.payload_mut().as_mut_ptr(), 0, 1);
            sample.assume_init()
        };
        Ok(Loan {
            sample,
            publisher: self,
        })
    }

    /// Publishes a copy of `message`.
    pub fn publish_copy(&mut self, message: &T) -> Result<usize, BusError> {
        self.publish_bytes(bytemuck::bytes_of(message))
    }

    /// Publishes a message given as its bytes, possibly cut after its used length (the rest
    /// is zero), as raw logs store it.
    pub fn publish_bytes(&mut self, bytes: &[u8]) -> Result<usize, BusError> {
        let size = core::mem::size_of::<T>();
        if bytes.len() > size {
            return Err(BusError::WrongSize {
                topic: T::TOPIC.to_string(),
                type_name: T::TYPE_NAME,
                expected: size,
                got: bytes.len(),
            });
        }
        let mut sample = self.port.loan_uninit().map_err(|e| BusError::Loan {
            topic: T::TOPIC.to_string(),
            reason: reason(e),
        })?;
        // SAFETY: we write all size_of::<T>() bytes (a prefix copied, the rest zeroed) and T
        // is Pod, so the result is a valid T.
        let sample = unsafe {
            let dst = sample.payload_mut().as_mut_ptr() as *mut u8;
            core::ptr::copy_nonoverlapping(bytes.as_ptr(), dst, bytes.len());
            core::ptr::write_bytes(dst.add(bytes.len()), 0, size - bytes.len());
            sample.assume_init()
        };
        self.send_sample(sample)
    }

    fn send_sample(&mut self, sample: SampleMut<ipc::Service, T, ()>) -> Result<usize, BusError> {
        let subscribers = self.subscriber_count();
        let receivers = sample.send().map_err(|e| BusError::Send {
            topic: T::TOPIC.to_string(),
            reason: reason(e),
        })?;
        self.sent += 1;
        // A subscriber whose buffer stayed full, or that has not yet mapped this publisher's
        // memory (it does so on its next receive), did not get the sample.
        let missed = subscribers.saturating_sub(receivers) as u64;
        if missed > 0 {
            self.dropped += missed;
        }
        if let Err(e) = self.notifier.notify() {
            tracing::warn!("topic {}: cannot wake subscribers: {e:?}", T::TOPIC);
        }
        Ok(receivers)
    }

    /// Wakes the subscribers without data, so that they receive, which makes them map this
    /// publisher's memory: until then a sample sent to them is lost.
    pub fn wake_subscribers(&self) {
        if let Err(e) = self.notifier.notify() {
            tracing::warn!("topic {}: cannot wake subscribers: {e:?}", T::TOPIC);
        }
    }

    /// Subscribers connected now.
    pub fn subscriber_count(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    pub fn stats(&self) -> PublisherStats {
        PublisherStats {
            sent: self.sent,
            dropped: self.dropped,
        }
    }
}

impl<T: Message> Loan<'_, T> {
    /// Publishes the message; returns how many subscribers it reached.
    pub fn send(self) -> Result<usize, BusError> {
        self.publisher.send_sample(self.sample)
    }
}

impl<T: Message> Deref for Loan<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.sample.payload()
    }
}

impl<T: Message> DerefMut for Loan<'_, T> {
    fn deref_mut(&mut self) -> &mut T {
        self.sample.payload_mut()
    }
}

fn port_error<T: Message>(port: &'static str, e: impl core::fmt::Debug) -> BusError {
    BusError::Port {
        topic: T::TOPIC.to_string(),
        port,
        reason: reason(e),
    }
}
