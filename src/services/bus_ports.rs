//! A stage's inboxes and outboxes on the bus: subscribers, and publishers that lend zeroed
//! loans of shared memory. The first transport failure of a turn is kept; after it every
//! inbox is empty and every outbox refuses, so the turn ends and the runner stops with it.

use std::cell::RefCell;

use aeos_bus::{Attachment, Bus, BusError, Publisher, Subscriber, Waiter};
use aeos_types::{Inbox, Message, Outbox, Topics};

/// The first transport failure since it was last taken.
#[derive(Default)]
pub struct Failure(RefCell<Option<BusError>>);

impl Failure {
    fn record(&self, error: BusError) {
        self.0.borrow_mut().get_or_insert(error);
    }

    fn happened(&self) -> bool {
        self.0.borrow().is_some()
    }

    pub fn take(&self) -> Option<BusError> {
        self.0.borrow_mut().take()
    }
}

struct BusInbox<'a, T: Message> {
    subscriber: &'a Subscriber<T>,
    failure: &'a Failure,
}

impl<T: Message> Inbox<T> for BusInbox<'_, T> {
    fn take_one(&mut self, take: &mut dyn FnMut(&T)) -> bool {
        if self.failure.happened() {
            return false;
        }
        self.subscriber.receive_one(take).unwrap_or_else(|e| {
            self.failure.record(e);
            false
        })
    }

    fn drain(&mut self, take: &mut dyn FnMut(&T)) -> usize {
        if self.failure.happened() {
            return 0;
        }
        self.subscriber.drain(take).unwrap_or_else(|e| {
            self.failure.record(e);
            0
        })
    }

    fn clear_wakeups(&mut self) {
        self.subscriber.clear_wakeups();
    }
}

struct BusOutbox<'a, T: Message> {
    publisher: &'a mut Publisher<T>,
    failure: &'a Failure,
}

impl<T: Message> Outbox<T> for BusOutbox<'_, T> {
    fn send_with(&mut self, write: &mut dyn FnMut(&mut T) -> bool) -> bool {
        if self.failure.happened() {
            return false;
        }
        let sent = self.publisher.loan_zeroed().and_then(|mut loan| {
            if write(&mut loan) {
                loan.send().map(|_| true)
            } else {
                Ok(false)
            }
        });
        sent.unwrap_or_else(|e| {
            self.failure.record(e);
            false
        })
    }
}

/// A stage's inputs on the bus.
pub trait InputTopics: Topics {
    type Subscribers;
    /// The first `waking` inputs can wake a waiter; the rest are side inputs, only read.
    fn subscribe(bus: &Bus, waking: usize) -> Result<Self::Subscribers, BusError>;
    /// Wakes `waiter` on the first `count` inputs.
    fn attach<'a>(
        waiter: &'a Waiter,
        subscribers: &'a Self::Subscribers,
        count: usize,
    ) -> Result<Vec<Attachment<'a>>, BusError>;
    fn with_inboxes<R>(
        subscribers: &Self::Subscribers,
        failure: &Failure,
        f: impl FnOnce(Self::Inboxes<'_>) -> R,
    ) -> R;
    /// Messages received over all inputs, and sequence gaps over the first `gap_counted`.
    fn counts(subscribers: &Self::Subscribers, gap_counted: usize) -> (u64, u64);
}

/// A stage's outputs on the bus.
pub trait OutputTopics: Topics {
    type Publishers;
    fn publishers(bus: &Bus) -> Result<Self::Publishers, BusError>;
    fn with_outboxes<R>(
        publishers: &mut Self::Publishers,
        failure: &Failure,
        f: impl FnOnce(Self::Outboxes<'_>) -> R,
    ) -> R;
    /// Messages sent and deliveries dropped over all outputs.
    fn counts(publishers: &Self::Publishers) -> (u64, u64);
    /// `12 lidar/scan out, 240 imu out`.
    fn summary(publishers: &Self::Publishers) -> String;
}

macro_rules! bus_topics {
    ($($t:ident $i:tt),+) => {
        impl<$($t: Message),+> InputTopics for ($($t,)+) {
            type Subscribers = ($(Subscriber<$t>,)+);

            fn subscribe(bus: &Bus, waking: usize) -> Result<Self::Subscribers, BusError> {
                Ok(($(if $i < waking {
                    bus.subscriber::<$t>()?
                } else {
                    bus.side_subscriber::<$t>()?
                },)+))
            }

            fn attach<'a>(
                waiter: &'a Waiter,
                subscribers: &'a Self::Subscribers,
                count: usize,
            ) -> Result<Vec<Attachment<'a>>, BusError> {
                let mut attached = Vec::new();
                $(if $i < count {
                    attached.push(waiter.attach(&subscribers.$i)?);
                })+
                Ok(attached)
            }

            fn with_inboxes<R>(
                subscribers: &Self::Subscribers,
                failure: &Failure,
                f: impl FnOnce(Self::Inboxes<'_>) -> R,
            ) -> R {
                f(($(&mut BusInbox { subscriber: &subscribers.$i, failure },)+))
            }

            fn counts(subscribers: &Self::Subscribers, gap_counted: usize) -> (u64, u64) {
                let (mut received, mut gaps) = (0, 0);
                $(
                    let stats = subscribers.$i.stats();
                    received += stats.received;
                    if $i < gap_counted {
                        gaps += stats.gaps;
                    }
                )+
                (received, gaps)
            }
        }

        impl<$($t: Message),+> OutputTopics for ($($t,)+) {
            type Publishers = ($(Publisher<$t>,)+);

            fn publishers(bus: &Bus) -> Result<Self::Publishers, BusError> {
                Ok(($(bus.publisher::<$t>()?,)+))
            }

            fn with_outboxes<R>(
                publishers: &mut Self::Publishers,
                failure: &Failure,
                f: impl FnOnce(Self::Outboxes<'_>) -> R,
            ) -> R {
                f(($(&mut BusOutbox { publisher: &mut publishers.$i, failure },)+))
            }

            fn counts(publishers: &Self::Publishers) -> (u64, u64) {
                let (mut sent, mut dropped) = (0, 0);
                $(
                    let stats = publishers.$i.stats();
                    sent += stats.sent;
                    dropped += stats.dropped;
                )+
                (sent, dropped)
            }

            fn summary(publishers: &Self::Publishers) -> String {
                [$(format!("{} {} out", publishers.$i.stats().sent, $t::TOPIC)),+].join(", ")
            }
        }
    };
}

bus_topics!(A 0);
bus_topics!(A 0, B 1);
bus_topics!(A 0, B 1, C 2);
bus_topics!(A 0, B 1, C 2, D 3);
