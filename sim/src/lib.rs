//! The point-cloud simulator of AEOS onboard.
//!
//! Scenes are geometry that rays can be cast against exactly (triangles, spheres,
//! cylinders, disks for imported point clouds) with a flight path through their free space.
//! A LiDAR model on a yaw rotor casts each return at the rotor angle and body pose of its
//! own instant; the IMU and encoder are synthesised from the same trajectory. Everything is
//! deterministic from a seed.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod flight_plan;
pub mod import;
pub mod lidar;
pub mod motion;
pub mod open_loop;
pub mod raycast;
pub mod realism;
pub mod rng;
pub mod scene;
mod simulator;

pub use flight_plan::{FlightPlan, FlightPlanError, START_NS};
pub use realism::Realism;
pub use rng::SimRng;
pub use simulator::{SensorFrame, Sim, SimConfig, SimError};
