//! Helpers shared by the tests and benchmarks of AEOS onboard (never by shipped code paths).
//!
//! - [`Percentiles`]: durations or values recorded into an HdrHistogram (3 significant
//!   figures), read back as p50/p90/p99/max.

mod percentiles;

pub use percentiles::{Percentiles, Summary};
