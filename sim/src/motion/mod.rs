//! Trajectories, IMU and encoder synthesis, motor dynamics.
//!
//! - [`Trajectory`]: a smooth (C4) body trajectory in time from waypoints, a path flown at
//!   constant speed, or a TUM file; position, velocity, acceleration, a multirotor's
//!   attitude (thrust along body z) and its body rates at any nanosecond.
//! - [`ImuSynth`]: specific force and angular rate of a [`MotionState`] with white noise and
//!   bias random walk; [`EncoderSynth`]: the rotor angle in ticks; [`Motor`]: the rotor's
//!   delayed, acceleration- and speed-limited response to speed commands, with the exact
//!   angle at any instant of the last advance.
//! - [`read_tum`] / [`write_tum`]: TUM trajectory files.

mod encoder;
mod human;
mod imu;
mod motor;
mod profile;
mod spline;
mod trajectory;
mod tum;

pub use encoder::{EncoderSynth, DEFAULT_TICKS_PER_REV};
pub use human::{human_like, PilotStyle};
pub use imu::{ImuNoise, ImuSynth};
pub use motor::{Motor, MotorLimits, COMMAND_QUEUE, SEGMENT_HISTORY};
pub use profile::follow_speed_profile;
pub use trajectory::{MotionState, Trajectory, TrajectoryError, Waypoint, GRAVITY};
pub use tum::{read_tum, read_tum_lines, write_tum, TumError, TumSample};

#[cfg(test)]
mod tests;
