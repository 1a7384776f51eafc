//! The pure core of the `ingest` stage of AEOS onboard.
//!
//! Raw sensor messages in, normalised messages out: IMU samples to SI units
//! ([`imu`]), rotor encoder ticks to an unwrapped angle and velocity ([`rotor`]), and LiDAR
//! packets to one filtered [`LidarScan`](aeos_types::LidarScan) per scan period with each
//! point's time offset and rotor angle ([`assembler`]). [`Ingest`] ties them together; it
//! allocates only when it is created and writes into caller-provided buffers, so the
//! process can let it write straight into shared memory. [`IngestStage`] is the pipeline
//! stage around it, and [`encoder_watch`] how far a process takes packets ahead of the
//! encoder.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod assembler;
pub mod config;
pub mod encoder_watch;
pub mod error;
pub mod imu;
pub mod ingest;
mod points_out;
pub mod rotor;
pub mod stage;

#[cfg(test)]
mod test_support;

pub use config::IngestConfig;
pub use error::IngestError;
pub use ingest::Ingest;
pub use stage::IngestStage;
