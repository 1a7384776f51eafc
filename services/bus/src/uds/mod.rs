//! The copy transport ([`crate::Transport::Copy`]): every message of a data topic copied
//! through a Unix domain stream socket, for measuring what zero-copy saves.
//!
//! The publisher of a topic listens on `/tmp/aeos-<domain>-uds/<topic>.sock` and writes each
//! message as one length-prefixed frame of its used bytes to every connected subscriber; a
//! subscriber connects lazily, reads frames into its own preallocated message, and a waiter
//! polls the subscribers' sockets.

pub mod frame;
mod link;
mod path;
mod publisher;
mod subscriber;
mod sys;
mod waiter;

pub(crate) use link::Link;
pub(crate) use path::{socket_dir, socket_path};
pub(crate) use publisher::UdsPublisher;
pub(crate) use subscriber::UdsSubscriber;
pub(crate) use waiter::{PollWaiter, Source};
