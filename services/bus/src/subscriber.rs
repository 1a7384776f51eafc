use std::cell::Cell;

use aeos_types::Message;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::error::reason;
use crate::node::{EventFactory, PubSubFactory};
#[cfg(feature = "copy-transport")]
use crate::uds::UdsSubscriber;
use crate::BusError;

/// What a subscriber has seen so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SubscriberStats {
    pub received: u64,
    /// Messages missing between consecutive sequence numbers.
    pub gaps: u64,
    /// Times the sequence went backwards (a publisher restarted or a replay looped).
    pub resets: u64,
}

/// Receives `T` from its topic, in shared memory (or with the copy transport, copied into
/// its own buffer), and counts sequence gaps.
pub struct Subscriber<T: Message> {
    port: Port<T>,
    last_seq: Cell<Option<u64>>,
    stats: Cell<SubscriberStats>,
}

// One per port, made once and never moved on the hot path: boxing would only add a hop.
// Without the `copy-transport` feature it has one variant: no tag, no branch on a receive.
#[allow(clippy::large_enum_variant)]
enum Port<T: Message> {
    ZeroCopy {
        port: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
        /// `None` for a side input, which is read but never waited on.
        listener: Option<Listener<ipc::Service>>,
        service: PubSubFactory<T>,
    },
    #[cfg(feature = "copy-transport")]
    Copy(UdsSubscriber<T>),
}

/// What a waiter waits on for a subscriber.
pub(crate) enum WaitSource<'a> {
    Listener(&'a Listener<ipc::Service>),
    #[cfg(feature = "copy-transport")]
    Link(&'a std::sync::Arc<std::sync::Mutex<crate::uds::Link>>),
}

impl<T: Message> Subscriber<T> {
    /// With `events`, a listener of the topic's wake-ups, to wait on; without, a side input:
    /// the publishers' wake-ups do not reach it, so none pile up for it to consume (one
    /// system call each: 40 encoder wake-ups a scan cost the controller 85 us).
    pub(crate) fn create(
        service: PubSubFactory<T>,
        events: Option<EventFactory>,
    ) -> Result<Self, BusError> {
        let port = service
            .subscriber_builder()
            .buffer_size(T::SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| port_error::<T>("subscriber", e))?;
        let listener = events
            .map(|events| {
                events
                    .listener_builder()
                    .create()
                    .map_err(|e| port_error::<T>("listener", e))
            })
            .transpose()?;
        Ok(Self::with_port(Port::ZeroCopy {
            port,
            listener,
            service,
        }))
    }

    /// A subscriber of the copy transport; it connects to the topic's socket lazily.
    #[cfg(feature = "copy-transport")]
    pub(crate) fn create_copy(domain: &str) -> Result<Self, BusError> {
        Ok(Self::with_port(Port::Copy(UdsSubscriber::create(domain)?)))
    }

    fn with_port(port: Port<T>) -> Self {
        Self {
            port,
            last_seq: Cell::new(None),
            stats: Cell::new(SubscriberStats::default()),
        }
    }

    /// Calls `on_message` for every message waiting, oldest first, without copying it out of
    /// shared memory (the copy transport has copied it already); returns how many there were.
    pub fn drain(&self, mut on_message: impl FnMut(&T)) -> Result<usize, BusError> {
        // The wake-ups are consumed after the messages that came with them, so that the
        // first one is handled without waiting for that system call; the second pass takes
        // what came in between, whose wake-up may just have been consumed.
        let mut count = 0;
        while self.receive_one(&mut on_message)? {
            count += 1;
        }
        self.clear_wakeups();
        while self.receive_one(&mut on_message)? {
            count += 1;
        }
        Ok(count)
    }

    /// Calls `on_message` for the oldest waiting message, if any.
    pub fn receive_one(&self, mut on_message: impl FnMut(&T)) -> Result<bool, BusError> {
        let port = match &self.port {
            Port::ZeroCopy { port, .. } => port,
            #[cfg(feature = "copy-transport")]
            Port::Copy(sockets) => {
                return sockets.receive_one(|message| {
                    self.account(message.trace().seq);
                    on_message(message);
                })
            }
        };
        let sample = port.receive().map_err(|e| BusError::Receive {
            topic: T::TOPIC.to_string(),
            reason: reason(e),
        })?;
        let Some(sample) = sample else {
            return Ok(false);
        };
        self.account(sample.payload().trace().seq);
        on_message(sample.payload());
        Ok(true)
    }

    /// Consumes pending wake-up events so that the next wait sleeps until new data (with the
    /// copy transport the data itself is the wake-up: nothing to consume).
    pub fn clear_wakeups(&self) {
        match &self.port {
            Port::ZeroCopy {
                listener: Some(listener),
                ..
            } => {
                if let Err(e) = listener.try_wait(|_| {}) {
                    tracing::warn!("topic {}: cannot read wake-up events: {e:?}", T::TOPIC);
                }
            }
            Port::ZeroCopy { listener: None, .. } => {}
            #[cfg(feature = "copy-transport")]
            Port::Copy(_) => {}
        }
    }

    fn account(&self, seq: u64) {
        let mut stats = self.stats.get();
        stats.received += 1;
        if T::SEQUENCED {
            match self.last_seq.get() {
                Some(last) if seq > last + 1 => {
                    let missing = seq - last - 1;
                    stats.gaps += missing;
                    tracing::warn!(
                        "topic {}: {missing} message(s) missing (seq {} .. {})",
                        T::TOPIC,
                        last + 1,
                        seq - 1
                    );
                }
                Some(last) if seq <= last => {
                    stats.resets += 1;
                    tracing::info!("topic {}: sequence restarted ({last} -> {seq})", T::TOPIC);
                }
                _ => {}
            }
            self.last_seq.set(Some(seq));
        }
        self.stats.set(stats);
    }

    pub fn stats(&self) -> SubscriberStats {
        self.stats.get()
    }

    /// Publishers connected now.
    pub fn publisher_count(&self) -> usize {
        match &self.port {
            Port::ZeroCopy { service, .. } => service.dynamic_config().number_of_publishers(),
            #[cfg(feature = "copy-transport")]
            Port::Copy(sockets) => sockets.publisher_count(),
        }
    }

    /// `None` for a side input of the zero-copy transport, which has nothing to wait on.
    pub(crate) fn wait_source(&self) -> Option<WaitSource<'_>> {
        match &self.port {
            Port::ZeroCopy { listener, .. } => listener.as_ref().map(WaitSource::Listener),
            #[cfg(feature = "copy-transport")]
            Port::Copy(sockets) => Some(WaitSource::Link(sockets.link())),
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
