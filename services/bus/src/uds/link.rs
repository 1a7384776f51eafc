//! A subscriber's connection to its topic's socket: connected lazily, reconnected after the
//! publisher goes away, and read frame by frame without blocking.

use std::io::{self, Read};
use std::os::fd::{AsRawFd, RawFd};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::frame::{self, HEADER_LEN};

/// Shortest time between two connection attempts.
const RETRY: Duration = Duration::from_millis(1);

pub(crate) struct Link {
    topic: &'static str,
    path: PathBuf,
    stream: Option<UnixStream>,
    last_attempt: Option<Instant>,
    /// Bytes of the current frame read so far, header included.
    got: usize,
    header: [u8; HEADER_LEN],
    /// Payload length of the current frame, once its header is in.
    len: usize,
    /// Bytes of the message buffer written since the last complete frame.
    touched: usize,
    connected_once: bool,
    /// A publisher of another user was refused (and said so).
    refused_once: bool,
}

/// What a read of the socket gave.
pub(crate) enum Progress {
    /// A whole frame of `len` payload bytes is in the buffer; the buffer's bytes up to
    /// `touched` may differ from zero.
    Frame { len: usize, touched: usize },
    /// Nothing complete yet (or not connected).
    Pending,
}

impl Link {
    pub(crate) fn new(topic: &'static str, path: PathBuf) -> Self {
        Self {
            topic,
            path,
            stream: None,
            last_attempt: None,
            got: 0,
            header: [0; HEADER_LEN],
            len: 0,
            touched: 0,
            connected_once: false,
            refused_once: false,
        }
    }

    /// Connects when not connected and the last attempt is a moment ago; returns the socket's
    /// descriptor when connected.
    pub(crate) fn connect_if_due(&mut self) -> Option<RawFd> {
        if self.stream.is_none() {
            let now = Instant::now();
            if self
                .last_attempt
                .is_none_or(|t| now.duration_since(t) >= RETRY)
            {
                self.last_attempt = Some(now);
                self.try_connect();
            }
        }
        self.stream.as_ref().map(|s| s.as_raw_fd())
    }

    fn try_connect(&mut self) {
        // No publisher yet (no file, or a stale one nobody listens on): try again later.
        let Ok(stream) = UnixStream::connect(&self.path) else {
            return;
        };
        match super::sys::peer_uid(stream.as_raw_fd()) {
            Ok(uid) if uid == super::sys::own_uid() => {}
            outcome => {
                // Logged once per link: the attempt repeats while the impostor listens.
                if !self.refused_once {
                    tracing::warn!(
                        "topic {}: refused the publisher on {} ({}): only uid {} is trusted",
                        self.topic,
                        self.path.display(),
                        outcome.map_or_else(
                            |e| format!("its user cannot be read: {e}"),
                            |uid| format!("uid {uid}")
                        ),
                        super::sys::own_uid()
                    );
                    self.refused_once = true;
                }
                return;
            }
        }
        if let Err(e) = stream.set_nonblocking(true) {
            tracing::warn!(
                "topic {}: cannot configure the socket {}: {e}",
                self.topic,
                self.path.display()
            );
            return;
        }
        if self.connected_once {
            tracing::info!(
                "topic {}: reconnected to {}",
                self.topic,
                self.path.display()
            );
        }
        self.connected_once = true;
        self.stream = Some(stream);
        self.got = 0;
    }

    pub(crate) fn is_connected(&self) -> bool {
        self.stream.is_some()
    }

    fn disconnect(&mut self, why: &str) {
        if self.got > 0 {
            tracing::warn!(
                "topic {}: {why} in the middle of a frame; reconnecting",
                self.topic
            );
        } else {
            tracing::info!("topic {}: {why}; reconnecting", self.topic);
        }
        self.stream = None;
        self.got = 0;
    }

    /// Reads what the socket has of the next frame into `buffer` (the message's bytes).
    pub(crate) fn read_frame(&mut self, buffer: &mut [u8]) -> Progress {
        loop {
            let Some(stream) = self.stream.as_mut() else {
                return Progress::Pending;
            };
            if self.got == HEADER_LEN + self.len && self.got >= HEADER_LEN {
                let (len, touched) = (self.len, self.touched);
                self.got = 0;
                self.touched = 0;
                return Progress::Frame { len, touched };
            }
            let read = if self.got < HEADER_LEN {
                stream.read(&mut self.header[self.got..])
            } else {
                stream.read(&mut buffer[self.got - HEADER_LEN..self.len])
            };
            match read {
                Ok(0) => {
                    self.disconnect("the publisher closed its socket");
                    return Progress::Pending;
                }
                Ok(n) => {
                    let was_header = self.got < HEADER_LEN;
                    self.got += n;
                    if !was_header {
                        self.touched = self.touched.max(self.got - HEADER_LEN);
                    } else if self.got == HEADER_LEN {
                        match frame::parse_header(&self.header, buffer.len()) {
                            Ok(len) => self.len = len,
                            Err(e) => {
                                tracing::warn!("topic {}: {e}", self.topic);
                                self.got = 0;
                                self.disconnect("a bad frame");
                                return Progress::Pending;
                            }
                        }
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Progress::Pending,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.disconnect(&format!("reading failed ({e})"));
                    return Progress::Pending;
                }
            }
        }
    }
}
