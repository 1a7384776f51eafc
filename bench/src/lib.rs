//! Benchmarks of AEOS onboard.
//!
//! Every figure is measured, across real processes where the shipped system crosses them,
//! and reported as percentiles of an HdrHistogram recorded in nanoseconds.
//!
//! - [`transport`]: one publish -> receive hop of a full `LidarScan` between two processes,
//!   zero-copy through `aeos-bus` (iceoryx2) against a copy through a Unix domain socket.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod ape;
pub mod lio_flight;
pub mod rte;
pub mod sim_scan;
pub mod transport;

pub use transport::BenchError;
