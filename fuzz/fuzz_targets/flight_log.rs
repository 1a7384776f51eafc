//! The `flight_log` fuzz target: [`bodies/flight_log.rs`](../bodies/flight_log.rs), which the corpus
//! replay of `tests/fuzz_corpora.rs` runs too.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../bodies/mod.rs"]
mod bodies;

fuzz_target!(|data: &[u8]| bodies::flight_log::run(data));
