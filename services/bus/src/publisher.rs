use std::ops::{Deref, DerefMut};
use std::time::Duration;

use aeos_types::Message;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::BackpressureAction;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut::SampleMut;

use crate::error::reason;
use crate::node::{EventFactory, PubSubFactory};
#[cfg(feature = "copy-transport")]
use crate::uds::{frame, UdsPublisher};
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
    port: Port<T>,
    stats: PublisherStats,
}

// One per port, made once and never moved on the hot path: boxing would only add a hop.
// Without the `copy-transport` feature it has one variant: no tag, no branch on a loan.
#[allow(clippy::large_enum_variant)]
enum Port<T: Message> {
    ZeroCopy(ShmPort<T>),
    #[cfg(feature = "copy-transport")]
    Copy {
        sockets: UdsPublisher,
        /// The one message a loan hands out.
        message: Box<T>,
    },
}

struct ShmPort<T: Message> {
    port: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    service: PubSubFactory<T>,
}

/// A zeroed message (in shared memory, or with the copy transport in the publisher's own
/// buffer), to be written in place and sent.
pub struct Loan<'a, T: Message> {
    inner: LoanInner<'a, T>,
    stats: &'a mut PublisherStats,
}

enum LoanInner<'a, T: Message> {
    ZeroCopy {
        sample: SampleMut<ipc::Service, T, ()>,
        port: &'a ShmPort<T>,
    },
    #[cfg(feature = "copy-transport")]
    Copy {
        message: &'a mut T,
        sockets: &'a UdsPublisher,
    },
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
            port: Port::ZeroCopy(ShmPort {
                port,
                notifier,
                service,
            }),
            stats: PublisherStats::default(),
        })
    }

    /// A publisher of the copy transport: listens on the topic's socket in the domain.
    #[cfg(feature = "copy-transport")]
    pub(crate) fn create_copy(config: &BusConfig) -> Result<Self, BusError> {
        let sockets = UdsPublisher::bind(
            &config.domain,
            T::TOPIC,
            frame::HEADER_LEN + core::mem::size_of::<T>(),
            T::SUBSCRIBER_BUFFER,
            config.delivery,
            config.max_block,
        )?;
        Ok(Self {
            port: Port::Copy {
                sockets,
                message: bytemuck::zeroed_box(),
            },
            stats: PublisherStats::default(),
        })
    }

    /// A message with every byte zero, to be written in place.
    pub fn loan_zeroed(&mut self) -> Result<Loan<'_, T>, BusError> {
        let inner = match &mut self.port {
            Port::ZeroCopy(port) => {
                let mut sample = port.port.loan_uninit().map_err(|e| BusError::Loan {
                    topic: T::TOPIC.to_string(),
                    reason: reason(e),
                })?;
                // SAFETY: T is Pod, so all-zero bytes are a valid T.
                let sample = unsafe {
                    core::ptr::write_bytes(sample.payload_mut().as_mut_ptr(), 0, 1);
                    sample.assume_init()
                };
                LoanInner::ZeroCopy { sample, port }
            }
            #[cfg(feature = "copy-transport")]
            Port::Copy { sockets, message } => {
                bytemuck::bytes_of_mut(&mut **message).fill(0);
                LoanInner::Copy {
                    message: &mut **message,
                    sockets,
                }
            }
        };
        Ok(Loan {
            inner,
            stats: &mut self.stats,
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
        match &mut self.port {
            Port::ZeroCopy(port) => {
                let mut sample = port.port.loan_uninit().map_err(|e| BusError::Loan {
                    topic: T::TOPIC.to_string(),
                    reason: reason(e),
                })?;
                // SAFETY: we write all size_of::<T>() bytes (a prefix copied, the rest zeroed)
                // and T is Pod, so the result is a valid T.
                let sample = unsafe {
                    let dst = sample.payload_mut().as_mut_ptr() as *mut u8;
                    core::ptr::copy_nonoverlapping(bytes.as_ptr(), dst, bytes.len());
                    core::ptr::write_bytes(dst.add(bytes.len()), 0, size - bytes.len());
                    sample.assume_init()
                };
                port.send(sample, &mut self.stats)
            }
            #[cfg(feature = "copy-transport")]
            Port::Copy { sockets, .. } => {
                // A whole message goes out cut after its used bytes, as a loan's would.
                let used = match bytemuck::try_from_bytes::<T>(bytes) {
                    Ok(message) => message.used_len().min(bytes.len()),
                    Err(_) => bytes.len(),
                };
                Ok(send_copy(sockets, &bytes[..used], &mut self.stats))
            }
        }
    }

    /// Wakes the subscribers without data, so that they receive, which makes them map this
    /// publisher's memory: until then a sample sent to them is lost. With the copy transport
    /// it takes the subscribers waiting to connect.
    pub fn wake_subscribers(&self) {
        match &self.port {
            Port::ZeroCopy(port) => port.notify(),
            #[cfg(feature = "copy-transport")]
            Port::Copy { sockets, .. } => sockets.accept_pending(),
        }
    }

    /// Subscribers connected now.
    pub fn subscriber_count(&self) -> usize {
        match &self.port {
            Port::ZeroCopy(port) => port.service.dynamic_config().number_of_subscribers(),
            #[cfg(feature = "copy-transport")]
            Port::Copy { sockets, .. } => sockets.subscriber_count(),
        }
    }

    pub fn stats(&self) -> PublisherStats {
        self.stats
    }
}

impl<T: Message> ShmPort<T> {
    fn send(
        &self,
        sample: SampleMut<ipc::Service, T, ()>,
        stats: &mut PublisherStats,
    ) -> Result<usize, BusError> {
        let subscribers = self.service.dynamic_config().number_of_subscribers();
        let receivers = sample.send().map_err(|e| BusError::Send {
            topic: T::TOPIC.to_string(),
            reason: reason(e),
        })?;
        stats.sent += 1;
        // A subscriber whose buffer stayed full, or that has not yet mapped this publisher's
        // memory (it does so on its next receive), did not get the sample.
        stats.dropped += subscribers.saturating_sub(receivers) as u64;
        self.notify();
        Ok(receivers)
    }

    fn notify(&self) {
        if let Err(e) = self.notifier.notify() {
            tracing::warn!("topic {}: cannot wake subscribers: {e:?}", T::TOPIC);
        }
    }
}

#[cfg(feature = "copy-transport")]
fn send_copy(sockets: &UdsPublisher, payload: &[u8], stats: &mut PublisherStats) -> usize {
    let sent = sockets.send(payload);
    stats.sent += 1;
    stats.dropped += sent.dropped;
    sent.receivers
}

impl<T: Message> Loan<'_, T> {
    /// Publishes the message; returns how many subscribers it reached.
    pub fn send(self) -> Result<usize, BusError> {
        match self.inner {
            LoanInner::ZeroCopy { sample, port } => port.send(sample, self.stats),
            #[cfg(feature = "copy-transport")]
            LoanInner::Copy { message, sockets } => {
                let used = message.used_len();
                Ok(send_copy(
                    sockets,
                    &bytemuck::bytes_of(message)[..used],
                    self.stats,
                ))
            }
        }
    }
}

impl<T: Message> Deref for Loan<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        match &self.inner {
            LoanInner::ZeroCopy { sample, .. } => sample.payload(),
            #[cfg(feature = "copy-transport")]
            LoanInner::Copy { message, .. } => message,
        }
    }
}

impl<T: Message> DerefMut for Loan<'_, T> {
    fn deref_mut(&mut self) -> &mut T {
        match &mut self.inner {
            LoanInner::ZeroCopy { sample, .. } => sample.payload_mut(),
            #[cfg(feature = "copy-transport")]
            LoanInner::Copy { message, .. } => message,
        }
    }
}

fn port_error<T: Message>(port: &'static str, e: impl core::fmt::Debug) -> BusError {
    BusError::Port {
        topic: T::TOPIC.to_string(),
        port,
        reason: reason(e),
    }
}
