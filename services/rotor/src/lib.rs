//! The serial link to the rotor's microcontroller (`docs/rotor-link.md`).
//!
//! - [`frame`]: COBS framing with a CRC-16, and a streaming decoder with fixed buffers.
//! - [`messages`]: the typed messages of protocol version 1.
//! - [`clock_sync`]: MCU microseconds to host nanoseconds (offset and skew).
//! - [`link`]: the host side of the protocol, independent of the transport.
//! - [`mcu_sim`]: a simulated MCU (clock, rotor dynamics, watchdog, fault injection).
//! - [`serial`]: the serial port, and reopening it with backoff.
//! - [`driver`]: a link pumped over a port.
//! - [`config`]: `[rotor]` of the onboard configuration.
//! - [`service`]: the process around it all.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod clock_sync;
pub mod config;
pub mod service;

pub use config::RotorServiceConfig;
pub use service::{run, RotorError};
pub mod driver;
pub mod frame;
pub mod link;
pub mod mcu_port;
pub mod mcu_sim;
pub mod messages;
pub mod serial;

#[cfg(test)]
mod test_harness;
