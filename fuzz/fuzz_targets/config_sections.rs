//! The `config_sections` fuzz target: [`bodies/config_sections.rs`](../bodies/config_sections.rs), which the corpus
//! replay of `tests/fuzz_corpora.rs` runs too.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../bodies/mod.rs"]
mod bodies;

fuzz_target!(|data: &[u8]| bodies::config_sections::run(data));
