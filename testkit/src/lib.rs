//! Helpers shared by the tests and benchmarks of AEOS onboard (never by shipped code paths).
//!
//! - [`Percentiles`]: durations or values recorded into an HdrHistogram (3 significant
//!   figures), read back as p50/p90/p99/max.
//! - [`TestRng`]: the simulator's deterministic generator, and [`unit_vector`].
//! - [`wait_until`]: a wait on a condition with a deadline.

// A helper of tests and benches: it may expect what cannot fail.
#![warn(clippy::print_stdout)]

mod percentiles;
mod rng;
mod wait;

pub use percentiles::{Percentiles, Summary};
pub use rng::{unit_vector, TestRng};
pub use wait::wait_until;
