use std::time::Duration;

use aeos_types::Message;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::error::reason;
use crate::subscriber::WaitSource;
#[cfg(feature = "copy-transport")]
use crate::uds::{PollWaiter, Source};
use crate::{stop, BusError, Subscriber};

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
    inner: Inner,
}

enum Inner {
    /// iceoryx2's WaitSet on the subscribers' listeners.
    ZeroCopy(WaitSet<ipc::Service>),
    #[cfg(feature = "copy-transport")]
    /// The copy transport: poll on the subscribers' sockets (and on the listeners of topics
    /// that stay on shared memory).
    Copy(PollWaiter),
}

/// Keeps a subscriber attached to a [`Waiter`] while it lives.
pub struct Attachment<'a> {
    _inner: AttachmentInner<'a>,
}

enum AttachmentInner<'a> {
    ZeroCopy {
        _guard: WaitSetGuard<'a, 'a, ipc::Service>,
    },
    #[cfg(feature = "copy-transport")]
    Copy { _guard: CopyAttachment<'a> },
}

#[cfg(feature = "copy-transport")]
struct CopyAttachment<'a> {
    waiter: &'a PollWaiter,
    id: u64,
}

#[cfg(feature = "copy-transport")]
impl Drop for CopyAttachment<'_> {
    fn drop(&mut self) {
        self.waiter.detach(self.id);
    }
}

impl Waiter {
    pub(crate) fn create() -> Result<Self, BusError> {
        stop::install();
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| BusError::Wait { reason: reason(e) })?;
        Ok(Self {
            inner: Inner::ZeroCopy(waitset),
        })
    }

    #[cfg(feature = "copy-transport")]
    pub(crate) fn create_copy() -> Self {
        stop::install();
        Self {
            inner: Inner::Copy(PollWaiter::create()),
        }
    }

    pub fn attach<'a, T: Message>(
        &'a self,
        subscriber: &'a Subscriber<T>,
    ) -> Result<Attachment<'a>, BusError> {
        let source = subscriber.wait_source().ok_or_else(|| BusError::Wait {
            reason: format!(
                "cannot attach {}: a side subscriber takes no wake-ups (use Bus::subscriber)",
                T::TOPIC
            ),
        })?;
        let inner = match (&self.inner, source) {
            (Inner::ZeroCopy(waitset), WaitSource::Listener(listener)) => {
                let guard = waitset
                    .attach_notification(listener)
                    .map_err(|e| BusError::Wait {
                        reason: format!("cannot attach {}: {e:?}", T::TOPIC),
                    })?;
                AttachmentInner::ZeroCopy { _guard: guard }
            }
            #[cfg(feature = "copy-transport")]
            (Inner::ZeroCopy(_), WaitSource::Link(_)) => {
                return Err(BusError::Wait {
                    reason: format!(
                        "cannot attach {}: a copy-transport subscriber to a zero-copy waiter",
                        T::TOPIC
                    ),
                })
            }
            #[cfg(feature = "copy-transport")]
            (Inner::Copy(waiter), WaitSource::Listener(listener)) => {
                // SAFETY: the descriptor belongs to the listener, which outlives the
                // attachment ('a); it is only polled, never closed here.
                let fd = unsafe { listener.file_descriptor().native_handle() };
                AttachmentInner::Copy {
                    _guard: CopyAttachment {
                        waiter,
                        id: waiter.attach(Source::Fd(fd)),
                    },
                }
            }
            #[cfg(feature = "copy-transport")]
            (Inner::Copy(waiter), WaitSource::Link(link)) => AttachmentInner::Copy {
                _guard: CopyAttachment {
                    waiter,
                    id: waiter.attach(Source::Link(link.clone())),
                },
            },
        };
        Ok(Attachment { _inner: inner })
    }

    /// Wakes the waiter also when `fd` (a serial port, a socket) is readable, for a service
    /// that waits on a device and on topics at once.
    pub fn attach_fd<'a>(&'a self, fd: &'a ExternalFd) -> Result<Attachment<'a>, BusError> {
        let inner = match &self.inner {
            Inner::ZeroCopy(waitset) => {
                let guard = waitset
                    .attach_notification(fd)
                    .map_err(|e| BusError::Wait {
                        reason: format!("cannot attach descriptor {}: {e:?}", fd.raw),
                    })?;
                AttachmentInner::ZeroCopy { _guard: guard }
            }
            #[cfg(feature = "copy-transport")]
            Inner::Copy(waiter) => AttachmentInner::Copy {
                _guard: CopyAttachment {
                    waiter,
                    id: waiter.attach(Source::Fd(fd.raw)),
                },
            },
        };
        Ok(Attachment { _inner: inner })
    }

    /// Blocks until events, `timeout`, or a stop signal; once a stop has been requested,
    /// every wait returns [`Wake::Stop`] at once.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, BusError> {
        if stop::requested() {
            return Ok(Wake::Stop);
        }
        match &self.inner {
            Inner::ZeroCopy(waitset) => wait_on(waitset, timeout),
            #[cfg(feature = "copy-transport")]
            Inner::Copy(waiter) => waiter.wait(timeout),
        }
    }
}

/// A descriptor owned by someone else (a serial port), to wait on with [`Waiter::attach_fd`].
#[derive(Debug)]
pub struct ExternalFd {
    raw: i32,
    descriptor: iceoryx2_bb_posix::file_descriptor::FileDescriptor,
}

impl ExternalFd {
    /// `None` when `raw` is not an open descriptor. It is never closed here: its owner must
    /// keep it open while it is attached.
    pub fn borrowed(raw: i32) -> Option<Self> {
        iceoryx2_bb_posix::file_descriptor::FileDescriptor::non_owning_new(raw)
            .map(|descriptor| Self { raw, descriptor })
    }
}

impl iceoryx2_bb_posix::file_descriptor::FileDescriptorBased for ExternalFd {
    fn file_descriptor(&self) -> &iceoryx2_bb_posix::file_descriptor::FileDescriptor {
        &self.descriptor
    }
}

impl iceoryx2_bb_posix::file_descriptor_set::SynchronousMultiplexing for ExternalFd {}

fn wait_on(waitset: &WaitSet<ipc::Service>, timeout: Duration) -> Result<Wake, BusError> {
    let mut woke = false;
    let result = if waitset.is_empty() {
        std::thread::sleep(timeout);
        Ok(WaitSetRunResult::AllEventsHandled)
    } else {
        waitset.wait_and_process_once_with_timeout(
            |_| {
                woke = true;
                CallbackProgression::Continue
            },
            timeout,
        )
    };
    let result = result.map_err(|e| BusError::Wait { reason: reason(e) })?;
    if stop::requested() || result == WaitSetRunResult::TerminationRequest {
        return Ok(Wake::Stop);
    }
    // Another signal (SIGCONT, say) that cut the wait short is not a stop.
    Ok(if woke { Wake::Events } else { Wake::Timeout })
}
