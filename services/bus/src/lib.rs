//! The only crate that touches iceoryx2.
//!
//! A [`Bus`] is one iceoryx2 node in a domain. From it come typed [`Publisher`]s and
//! [`Subscriber`]s for the topics of `aeos-types`, each with the project's QoS, and a
//! [`Waiter`] that sleeps on their events (no busy loop) and wakes on SIGINT/SIGTERM, a
//! stop request that nothing after it undoes ([`stop`]).
//!
//! Large payloads are never built on the stack: [`Publisher::loan_zeroed`] hands out a
//! zeroed message already in shared memory, the stage writes into it, [`Loan::send`]
//! publishes it and wakes the subscribers.
//!
//! With the `copy-transport` feature, [`Transport::Copy`] (`AEOS_TRANSPORT=copy`) moves
//! every data topic's messages through Unix domain sockets instead, with the same types
//! (see [`uds`]), to measure the zero-copy gain. Without it (the build that ships) the
//! ports have the shared-memory path alone, and a bus asked for the copy transport refuses
//! to open ([`BusError::TransportNotBuilt`]).

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

mod clock;
mod config;
mod dynamic;
mod error;
mod node;
pub mod private_dir;
mod publisher;
mod status;
pub mod stop;
mod subscriber;
pub mod uds;
pub mod user_space;
mod waiter;

pub use clock::{monotonic_ns, sleep_until};
pub use config::{BusConfig, Delivery, Transport};

pub use dynamic::{
    kind_of_topic, open_byte_publisher, open_byte_subscriber, BytePublisher, ByteSubscriber,
};
pub use error::BusError;
pub use node::Bus;
pub use publisher::{Loan, Publisher, PublisherStats};
pub use status::{ServiceCounters, StatusReporter};
pub use subscriber::{Subscriber, SubscriberStats};
pub use waiter::{Attachment, ExternalFd, Waiter, Wake};
