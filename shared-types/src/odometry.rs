use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::{Trace, SCAN_MAX_POINTS};

/// The LIO estimate (`lio/odometry`): `world_from_body` pose, velocity in the world frame,
/// and the 6x6 pose covariance, row-major, ordered (rotation x y z, position x y z), with
/// the rotation error on the right (body frame).
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct Odometry {
    pub trace: Trace,
    pub time_ns: u64,
    pub position: [f64; 3],
    /// Unit quaternion x, y, z, w.
    pub orientation: [f64; 4],
    pub velocity: [f64; 3],
    pub covariance: [f64; 36],
    /// Bit i set: direction i of the covariance order is poorly constrained.
    pub degenerate_mask: u32,
    pub status: u32,
}

/// A deskewed point in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct WorldPoint {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub intensity: f32,
}

/// A deskewed scan in the world frame (`lio/registered`).
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct RegisteredScan {
    pub trace: Trace,
    pub time_ns: u64,
    pub len: u32,
    pub _reserved: u32,
    pub points: [WorldPoint; SCAN_MAX_POINTS],
}

impl RegisteredScan {
    pub fn points(&self) -> &[WorldPoint] {
        &self.points[..(self.len as usize).min(SCAN_MAX_POINTS)]
    }
}

/// The simulator's truth at a scan's end (`sim/ground_truth`): `world_from_body` and the
/// rotor, for evaluating odometry.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct GroundTruth {
    pub trace: Trace,
    pub time_ns: u64,
    pub position: [f64; 3],
    /// Unit quaternion x, y, z, w.
    pub orientation: [f64; 4],
    pub velocity: [f64; 3],
    /// Rotor angle (unwrapped, rad) and speed (rad/s).
    pub rotor_angle: f64,
    pub rotor_speed: f64,
}
