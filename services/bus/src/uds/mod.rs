//! The copy transport ([`crate::Transport::Copy`]): every message of a data topic copied
//! through a Unix domain stream socket, for measuring what zero-copy saves.
//!
//! The publisher of a topic listens on `/tmp/aeos-<domain>-uds/<topic>.sock` and writes each
//! message as one length-prefixed frame of its used bytes to every connected subscriber; a
//! subscriber connects lazily, reads frames into its own preallocated message, and a waiter
//! polls the subscribers' sockets.
//!
//! Only this user's processes take part: the directory is created mode 700 and refused when
//! another user owns it or may write to it, and each end checks the other's user id
//! (SO_PEERCRED) and drops a connection from anyone else.
//!
//! Only [`frame`], the wire format that `aeos bench transport` shares, is always built; the
//! transport itself only with the `copy-transport` feature.

pub mod frame;
mod sys;

#[cfg(feature = "copy-transport")]
mod link;
#[cfg(feature = "copy-transport")]
mod path;
#[cfg(feature = "copy-transport")]
mod publisher;
#[cfg(feature = "copy-transport")]
mod subscriber;
#[cfg(feature = "copy-transport")]
mod waiter;

#[cfg(feature = "copy-transport")]
pub(crate) use crate::private_dir::own_private_dir;
#[cfg(feature = "copy-transport")]
pub(crate) use link::Link;
#[cfg(feature = "copy-transport")]
pub(crate) use path::{socket_dir, socket_path};
#[cfg(feature = "copy-transport")]
pub(crate) use publisher::UdsPublisher;
#[cfg(feature = "copy-transport")]
pub(crate) use subscriber::UdsSubscriber;
#[cfg(feature = "copy-transport")]
pub(crate) use waiter::{PollWaiter, Source};
