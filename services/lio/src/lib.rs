//! LiDAR-inertial odometry for a LiDAR on a turning rotor (FAST-LIO2's structure, written
//! from the published method): deskew through the time-varying body <- rotor <- LiDAR
//! chain, an iterated error-state Kalman filter on the manifold, and an incremental voxel
//! map. [`stage::LioStage`] is the pipeline stage around it.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod deskew;
pub mod odometry;
pub mod propagation;
pub mod settings;
pub mod stage;
pub mod update;
pub mod voxel_map;
pub mod wire;

pub use stage::LioStage;
