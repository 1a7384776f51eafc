//! Topics chosen at run time by name: the recorder and replay move raw message bytes of
//! whatever type a topic carries.

use aeos_types::{with_message_type, Message, MessageKind, ALL_TOPICS};

use crate::{
    Attachment, Bus, BusError, Publisher, PublisherStats, Subscriber, SubscriberStats, Waiter,
};

/// A publisher of some message type, fed with the message's bytes.
pub trait BytePublisher {
    fn kind(&self) -> MessageKind;
    /// Publishes a message given as its bytes, possibly cut after its used length.
    fn publish_bytes(&mut self, bytes: &[u8]) -> Result<usize, BusError>;
    fn subscriber_count(&self) -> usize;
    fn wake_subscribers(&self);
    fn stats(&self) -> PublisherStats;
}

/// A subscriber of some message type that hands out each message's bytes.
pub trait ByteSubscriber {
    fn kind(&self) -> MessageKind;
    /// Calls `on_message` with the full bytes of every waiting message, oldest first.
    fn drain_bytes(&self, on_message: &mut dyn FnMut(&[u8])) -> Result<usize, BusError>;
    fn attach<'a>(&'a self, waiter: &'a Waiter) -> Result<Attachment<'a>, BusError>;
    fn stats(&self) -> SubscriberStats;
    fn publisher_count(&self) -> usize;
}

impl<T: Message> BytePublisher for Publisher<T> {
    fn kind(&self) -> MessageKind {
        kind_of::<T>()
    }
    fn publish_bytes(&mut self, bytes: &[u8]) -> Result<usize, BusError> {
        Publisher::publish_bytes(self, bytes)
    }
    fn subscriber_count(&self) -> usize {
        Publisher::subscriber_count(self)
    }
    fn wake_subscribers(&self) {
        Publisher::wake_subscribers(self)
    }
    fn stats(&self) -> PublisherStats {
        Publisher::stats(self)
    }
}

impl<T: Message> ByteSubscriber for Subscriber<T> {
    fn kind(&self) -> MessageKind {
        kind_of::<T>()
    }
    fn drain_bytes(&self, on_message: &mut dyn FnMut(&[u8])) -> Result<usize, BusError> {
        self.drain(|m| on_message(bytemuck::bytes_of(m)))
    }
    fn attach<'a>(&'a self, waiter: &'a Waiter) -> Result<Attachment<'a>, BusError> {
        waiter.attach(self)
    }
    fn stats(&self) -> SubscriberStats {
        Subscriber::stats(self)
    }
    fn publisher_count(&self) -> usize {
        Subscriber::publisher_count(self)
    }
}

fn kind_of<T: Message>() -> MessageKind {
    // Every Message type is listed in ALL_TOPICS; the fallback is never taken.
    MessageKind::from_type_name(T::TYPE_NAME).unwrap_or(MessageKind::ServiceStatus)
}

/// The message kind of a topic name, or an error listing the known topics.
pub fn kind_of_topic(topic: &str) -> Result<MessageKind, BusError> {
    MessageKind::from_topic(topic).ok_or_else(|| BusError::UnknownTopic {
        topic: topic.to_string(),
        known: ALL_TOPICS.map(|k| k.topic()).join(", "),
    })
}

pub fn open_byte_publisher(
    bus: &Bus,
    kind: MessageKind,
) -> Result<Box<dyn BytePublisher>, BusError> {
    with_message_type!(kind, T => Ok(Box::new(bus.publisher::<T>()?) as Box<dyn BytePublisher>))
}

pub fn open_byte_subscriber(
    bus: &Bus,
    kind: MessageKind,
) -> Result<Box<dyn ByteSubscriber>, BusError> {
    with_message_type!(kind, T => Ok(Box::new(bus.subscriber::<T>()?) as Box<dyn ByteSubscriber>))
}
