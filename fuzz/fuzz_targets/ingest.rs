//! The `ingest` fuzz target: [`bodies/ingest.rs`](../bodies/ingest.rs), which the corpus
//! replay of `tests/fuzz_corpora.rs` runs too.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../bodies/mod.rs"]
mod bodies;

fuzz_target!(|data: &[u8]| bodies::ingest::run(data));
