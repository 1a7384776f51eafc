//! The bodies of the fuzz targets, shared by `fuzz/fuzz_targets/` (cargo-fuzz) and by the
//! corpus replay in `tests/fuzz_corpora.rs` (CI).
#![allow(dead_code)]

pub mod config_sections;
pub mod file_input;
pub mod flight_log;
pub mod ingest;
pub mod map_and_tum;
pub mod ros2_decode;
