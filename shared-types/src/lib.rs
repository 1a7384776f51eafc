//! The wire contract of AEOS onboard.
//!
//! Every message that crosses a process boundary is defined here: `#[repr(C)]`, fixed
//! capacity, [`ZeroCopySend`](iceoryx2::prelude::ZeroCopySend) for iceoryx2 and
//! [`bytemuck::Pod`] so that it can be zero-initialised in shared memory and logged as raw
//! bytes. No heap types cross the wire. Every message carries a [`Trace`].
//!
//! Units are SI, angles radians, times nanoseconds as `u64`.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod clock;
mod control;
mod frames;
mod limits;
mod message;
mod motion;
mod odometry;
mod panorama;
mod ports;
mod scan;
mod sensor;
mod sensor_model;
mod single_output;
mod stage_core;
mod stamp_gate;
mod status;
mod trace;

pub use clock::{monotonic_ns, Clock, MonotonicClock, NoClock};
pub use control::{MotorCommand, PolicyId, UncertaintyProfile};
pub use frames::RigidTransform;
pub use limits::*;
pub use message::{Message, MessageKind, ALL_TOPICS};
pub use motion::{Encoder, Imu};
pub use odometry::{GroundTruth, Odometry, RegisteredScan, WorldPoint};
pub use panorama::Panorama;
pub use ports::{InPlace, Inbox, InputErrors, Outbox, Topics};
pub use scan::{scan_flags, LidarScan, ScanPoint};
pub use sensor::{
    AccelUnit, GyroUnit, LidarPacket, RawEncoder, RawImu, RawLidarPoint, STANDARD_GRAVITY_M_S2,
};
pub use sensor_model::{
    FieldOfView, Mounting, ScanPattern, SensorModel, SensorModelError, SensorSettings,
    SENSOR_PRESETS,
};
pub use single_output::SideInputSet;
pub use stage_core::{Accepts, Inboxes, Outboxes, PipelineStage, StageCore};
pub use stamp_gate::{StampGate, StampVerdict};
pub use status::{ServiceName32, ServiceStatus};
pub use trace::{Stage, Trace, STAGE_COUNT};

#[cfg(test)]
mod tests;
