//! The `map_and_tum` fuzz target: [`bodies/map_and_tum.rs`](../bodies/map_and_tum.rs), which the corpus
//! replay of `tests/fuzz_corpora.rs` runs too.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../bodies/mod.rs"]
mod bodies;

fuzz_target!(|data: &[u8]| bodies::map_and_tum::run(data));
