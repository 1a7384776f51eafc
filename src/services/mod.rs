//! Process shells: each subscribes, calls its stage core into loaned shared memory, sends.

pub mod controller;
pub mod error_log;
pub mod ingest;
pub mod lio;
pub mod panorama;
pub mod sim;
pub mod uncertainty;
