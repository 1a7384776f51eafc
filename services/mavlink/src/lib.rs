//! Odometry to the autopilot: `lio/odometry` as MAVLink `ODOMETRY` (#331) in PX4's
//! external-vision conventions, with HEARTBEAT, the autopilot's liveness and TIMESYNC.
//!
//! - [`frames`] - our z-up world and FLU body to PX4's `MAV_FRAME_LOCAL_FRD` and
//!   `MAV_FRAME_BODY_FRD`, and the covariance into MAVLink's order.
//! - [`odometry`] - one `ODOMETRY` from one `Odometry` (quality, reset counter).
//! - [`liveness`] - our heartbeat's schedule, the autopilot seen or lost.
//! - [`timesync`] - TIMESYNC answered and measured.
//! - [`config`] - the service's configuration, [`MavlinkServiceConfig`].
//! - [`link`] - [`MavlinkLink`], the connection with its receive thread; usable without the
//!   bus.
//! - [`service`] - [`run`], the process loop on the bus.
//!
//! See `docs/mavlink.md` for the conventions and their sources.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod config;
mod error;
pub mod frames;
pub mod link;
pub mod liveness;
pub mod odometry;
pub mod service;
pub mod timesync;

pub use config::{MavlinkServiceConfig, TimeBase, MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY};
pub use error::MavlinkError;
pub use link::{LinkCounters, MavlinkLink};
pub use liveness::AutopilotState;
pub use odometry::OdometryEncoder;
pub use service::run;

/// The `mavlink` crate's common dialect, for callers that build or read messages.
pub use mavlink::dialects::common as dialect;
