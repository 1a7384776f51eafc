//! Flight logs in MCAP.
//!
//! Every topic is logged as its raw `aeos-types` bytes on a channel of its own (see
//! [`format`]), so that [`replay`] publishes exactly what was recorded; point clouds, depth
//! panoramas and poses are logged a second time as Foxglove messages for viewing. MCAP writing
//! allocates and may stall for milliseconds, so it lives here, in the recorder's writer
//! thread, never in a real-time stage.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

mod error;
mod file_source;
pub mod format;
mod foxglove_view;
mod message_buf;
mod reader;
mod recorder;
mod reorder;
mod replayer;
pub mod ros2;
mod sensor_metadata;
pub mod synthetic;
mod writer;

pub use error::LogError;
pub use message_buf::MessageBuf;
pub use reader::{FlightLog, LogSummary, RawRecord, TopicSummary};
pub use recorder::{record, RecordOptions, RecordReport};
pub use reorder::TimeOrdered;
pub use replayer::{
    replay, replay_into, replay_with_progress, shift_message_times, ReplayOptions, ReplayProgress,
    ReplayReport, Speed,
};
pub use sensor_metadata::{SENSOR_METADATA, SENSOR_MODEL_KEY};
pub use writer::{FlightWriter, WriterOptions};
