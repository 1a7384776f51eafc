//! Process shells: each subscribes, calls its stage core into loaned shared memory, sends.

pub mod error_log;
pub mod ingest;
pub mod lio;
pub mod sim;
