//! The publishing end of a topic's socket: listens, takes subscribers without blocking, and
//! writes each message as one frame to every one of them.

use std::cell::RefCell;
use std::io;
use std::os::fd::{AsRawFd, RawFd};
use std::os::unix::fs::MetadataExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::{frame, own_private_dir, socket_dir, socket_path, sys};
use crate::{BusError, Delivery};

/// Send buffer asked for per subscriber at the least (the kernel default).
const MIN_SEND_BUFFER: usize = 212_992;
/// And at the most: `net.core.wmem_max` caps it anyway.
const MAX_SEND_BUFFER: usize = 4 << 20;

/// The listening socket of one topic and its connected subscribers.
pub(crate) struct UdsPublisher {
    topic: &'static str,
    path: PathBuf,
    /// Device and inode of the socket file we bound, so that drop removes only our own.
    file_id: (u64, u64),
    listener: UnixListener,
    peers: RefCell<Vec<Peer>>,
    send_buffer: usize,
    delivery: Delivery,
    max_block: Duration,
}

struct Peer {
    stream: UnixStream,
    /// The send buffer the kernel granted.
    capacity: usize,
}

/// What one send did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Sent {
    pub receivers: usize,
    pub dropped: u64,
}

enum Outcome {
    Delivered,
    /// Not sent to this subscriber; its stream is intact.
    Dropped,
    /// Cut off mid-frame after `max_block`: the stream is unusable, the subscriber is let go
    /// (it reconnects) and the message counts as dropped.
    Broken,
    /// The subscriber has gone.
    Gone,
}

impl UdsPublisher {
    /// Binds the topic's socket, replacing a stale file that no live publisher listens on.
    /// `frame_bytes` (header and largest payload) and `buffer_frames` size the subscribers'
    /// send buffers.
    pub(crate) fn bind(
        domain: &str,
        topic: &'static str,
        frame_bytes: usize,
        buffer_frames: usize,
        delivery: Delivery,
        max_block: Duration,
    ) -> Result<Self, BusError> {
        let path = socket_path(domain, topic)?;
        let error = |op: &'static str, error: io::Error| BusError::Socket {
            topic: topic.to_string(),
            path: path.clone(),
            op,
            error,
        };
        let dir = socket_dir(domain)?;
        own_private_dir(&dir).map_err(|e| BusError::Socket {
            topic: topic.to_string(),
            path: dir.clone(),
            op: "create the directory of",
            error: e,
        })?;
        if path.exists() {
            if UnixStream::connect(&path).is_ok() {
                return Err(BusError::TopicTaken {
                    topic: topic.to_string(),
                    path,
                });
            }
            tracing::info!(
                "topic {topic}: removing the stale socket {}",
                path.display()
            );
            std::fs::remove_file(&path).map_err(|e| error("remove the stale", e))?;
        }
        let listener = match UnixListener::bind(&path) {
            // The domain's last other publisher removed the directory just now: once more.
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                own_private_dir(&dir).and_then(|()| UnixListener::bind(&path))
            }
            bound => bound,
        }
        .map_err(|e| error("bind", e))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| error("configure", e))?;
        let meta = std::fs::metadata(&path).map_err(|e| error("inspect", e))?;
        let send_buffer = frame_bytes
            .saturating_mul(buffer_frames.max(1))
            .clamp(MIN_SEND_BUFFER, MAX_SEND_BUFFER);
        Ok(Self {
            topic,
            path,
            file_id: (meta.dev(), meta.ino()),
            listener,
            peers: RefCell::new(Vec::new()),
            send_buffer,
            delivery,
            max_block,
        })
    }

    /// Takes the subscribers waiting to connect, without blocking.
    pub(crate) fn accept_pending(&self) {
        let mut peers = self.peers.borrow_mut();
        loop {
            match self.listener.accept() {
                Ok((stream, _)) if !self.same_user(&stream) => {}
                Ok((stream, _)) => match self.configure(&stream) {
                    Ok(capacity) => peers.push(Peer { stream, capacity }),
                    Err(e) => tracing::warn!(
                        "topic {}: cannot configure a subscriber's socket on {}: {e}",
                        self.topic,
                        self.path.display()
                    ),
                },
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    tracing::warn!(
                        "topic {}: cannot accept on {}: {e}",
                        self.topic,
                        self.path.display()
                    );
                    return;
                }
            }
        }
    }

    /// Whether the subscriber runs as this user; another user's connection is dropped.
    fn same_user(&self, stream: &UnixStream) -> bool {
        match sys::peer_uid(stream.as_raw_fd()) {
            Ok(uid) if uid == sys::own_uid() => true,
            Ok(uid) => {
                tracing::warn!(
                    "topic {}: refused a subscriber of uid {uid} on {}: only uid {} takes part",
                    self.topic,
                    self.path.display(),
                    sys::own_uid()
                );
                false
            }
            Err(e) => {
                tracing::warn!(
                    "topic {}: refused a subscriber on {} whose user cannot be read: {e}",
                    self.topic,
                    self.path.display()
                );
                false
            }
        }
    }

    fn configure(&self, stream: &UnixStream) -> io::Result<usize> {
        stream.set_nonblocking(true)?;
        sys::set_send_buffer(stream.as_raw_fd(), self.send_buffer)
    }

    /// Subscribers connected now (those that hung up are let go first).
    pub(crate) fn subscriber_count(&self) -> usize {
        self.accept_pending();
        let mut peers = self.peers.borrow_mut();
        // A subscriber never writes: readable means its end is closed.
        let mut fds: Vec<libc::pollfd> = peers
            .iter()
            .map(|p| libc::pollfd {
                fd: p.stream.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            })
            .collect();
        if sys::poll(&mut fds, Some(Duration::ZERO)).is_ok() {
            let mut hung_up = fds.iter().map(|f| f.revents != 0);
            peers.retain(|_| !hung_up.next().unwrap_or(false));
        }
        peers.len()
    }

    /// Writes `payload` as one frame to every subscriber.
    pub(crate) fn send(&self, payload: &[u8]) -> Sent {
        self.accept_pending();
        let mut sent = Sent::default();
        self.peers
            .borrow_mut()
            .retain(|peer| match self.deliver(peer, payload) {
                Outcome::Delivered => {
                    sent.receivers += 1;
                    true
                }
                Outcome::Dropped => {
                    sent.dropped += 1;
                    true
                }
                Outcome::Broken => {
                    sent.dropped += 1;
                    false
                }
                Outcome::Gone => false,
            });
        sent
    }

    fn deliver(&self, peer: &Peer, payload: &[u8]) -> Outcome {
        let fd = peer.stream.as_raw_fd();
        let total = frame::HEADER_LEN + payload.len();
        if self.delivery == Delivery::Realtime && !fits(fd, total, peer.capacity) {
            return Outcome::Dropped;
        }
        // Realtime: the frame fits, so this hardly waits; lossless: wait for room. Either
        // way a frame once started is finished, or the stream is given up.
        match frame::send_frame(fd, payload, Instant::now() + self.max_block) {
            Ok(()) => Outcome::Delivered,
            Err(f) if f.error.kind() == io::ErrorKind::TimedOut => self.gave_up(f.written),
            Err(f) => {
                tracing::info!("topic {}: a subscriber left ({})", self.topic, f.error);
                Outcome::Gone
            }
        }
    }

    fn gave_up(&self, written: usize) -> Outcome {
        if written == 0 {
            return Outcome::Dropped;
        }
        tracing::warn!(
            "topic {}: a subscriber took no more of a frame for {:?}; letting it go",
            self.topic,
            self.max_block
        );
        Outcome::Broken
    }
}

/// Whether a frame of `len` bytes goes into the socket now without waiting: nothing queued
/// (a frame larger than the buffer is then finished as the subscriber reads), or room for it
/// with the kernel's per-buffer overhead.
fn fits(fd: RawFd, len: usize, capacity: usize) -> bool {
    match sys::queued_bytes(fd) {
        Ok(0) | Err(_) => true,
        Ok(queued) => queued + len + len / 32 + 4096 <= capacity,
    }
}

impl Drop for UdsPublisher {
    fn drop(&mut self) {
        let ours = std::fs::metadata(&self.path)
            .map(|m| (m.dev(), m.ino()) == self.file_id)
            .unwrap_or(false);
        if ours {
            if let Err(e) = std::fs::remove_file(&self.path) {
                tracing::warn!("cannot remove {}: {e}", self.path.display());
            }
        }
        if let Some(dir) = self.path.parent() {
            // Only once the last topic of the domain is gone.
            let _ = std::fs::remove_dir(dir);
        }
    }
}
