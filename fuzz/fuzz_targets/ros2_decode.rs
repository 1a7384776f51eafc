//! The `ros2_decode` fuzz target: [`bodies/ros2_decode.rs`](../bodies/ros2_decode.rs), which the corpus
//! replay of `tests/fuzz_corpora.rs` runs too.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../bodies/mod.rs"]
mod bodies;

fuzz_target!(|data: &[u8]| bodies::ros2_decode::run(data));
