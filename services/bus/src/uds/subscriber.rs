//! The subscribing end: frames read into one preallocated message per subscriber (that read
//! is the copy the transport costs; nothing is allocated per message).

use std::cell::{Cell, RefCell};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use aeos_types::Message;

use super::link::Progress;
use super::{socket_path, Link};
use crate::BusError;

pub(crate) struct UdsSubscriber<T: Message> {
    link: Arc<Mutex<Link>>,
    message: RefCell<Box<T>>,
    /// Bytes of `message` past which all are zero.
    dirty: Cell<usize>,
}

impl<T: Message> UdsSubscriber<T> {
    /// A subscriber of `T`'s topic in `domain`; it connects on its first receive or wait.
    pub(crate) fn create(domain: &str) -> Result<Self, BusError> {
        let mut link = Link::new(T::TOPIC, socket_path(domain, T::TOPIC)?);
        link.connect_if_due();
        Ok(Self {
            link: Arc::new(Mutex::new(link)),
            message: RefCell::new(bytemuck::zeroed_box()),
            dirty: Cell::new(0),
        })
    }

    /// Calls `on_message` with the next whole message, if the socket has one.
    pub(crate) fn receive_one(&self, on_message: impl FnOnce(&T)) -> Result<bool, BusError> {
        let mut message = self
            .message
            .try_borrow_mut()
            .map_err(|_| BusError::Receive {
                topic: T::TOPIC.to_string(),
                reason: "receive called again from inside its own callback".to_string(),
            })?;
        let bytes = bytemuck::bytes_of_mut(&mut **message);
        let progress = {
            let mut link = lock(&self.link);
            link.connect_if_due();
            link.read_frame(bytes)
        };
        let Progress::Frame { len, touched } = progress else {
            return Ok(false);
        };
        // Frames carry the used bytes only: the rest of the message is zero, as in a loan.
        let dirty = self.dirty.get().max(touched);
        if dirty > len {
            bytes[len..dirty].fill(0);
        }
        self.dirty.set(len);
        on_message(&message);
        Ok(true)
    }

    /// 1 while connected to the topic's publisher, else 0 (after trying to connect).
    pub(crate) fn publisher_count(&self) -> usize {
        let mut link = lock(&self.link);
        link.connect_if_due();
        usize::from(link.is_connected())
    }

    /// The connection, for a waiter to poll.
    pub(crate) fn link(&self) -> &Arc<Mutex<Link>> {
        &self.link
    }
}

pub(crate) fn lock(link: &Mutex<Link>) -> MutexGuard<'_, Link> {
    // A panic elsewhere cannot leave the link half-updated in a way that matters here.
    link.lock().unwrap_or_else(PoisonError::into_inner)
}
