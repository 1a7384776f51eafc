//! placeholder, filled by the crate's author

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]
