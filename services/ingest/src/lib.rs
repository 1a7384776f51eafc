//! The pure core of the `ingest` stage of AEOS onboard.
//!
//! Raw sensor messages in, normalised messages out: IMU samples to SI units
//! ([`imu`]), rotor encoder ticks to an unwrapped angle and velocity ([`rotor`]), and LiDAR
//! packets to one filtered [`LidarScan`](aeos_types::LidarScan) per scan period with each
//! point's time offset and rotor angle ([`assembler`]). [`Ingest`] ties them together; it
//! allocates only when it is created and writes into caller-provided buffers, so the
//! process shell can let it write straight into shared memory.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod assembler;
pub mod config;
pub mod error;
pub mod imu;
pub mod ingest;
pub mod rotor;

#[cfg(test)]
mod test_support;

pub use config::IngestConfig;
pub use error::IngestError;
pub use ingest::Ingest;
