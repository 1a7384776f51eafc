//! Helpers shared by the tests and benchmarks of AEOS onboard (never by shipped code paths).
//!
//! - [`Percentiles`]: durations or values recorded into an HdrHistogram (3 significant
//!   figures), read back as p50/p90/p99/max.
//! - [`TestRng`]: one deterministic random generator (SplitMix64).

// A helper of tests and benches: it may expect what cannot fail.
#![warn(clippy::print_stdout)]

mod percentiles;
mod rng;

pub use percentiles::{Percentiles, Summary};
pub use rng::TestRng;
