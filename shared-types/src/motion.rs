//! Normalised inertial and encoder samples (`imu`, `encoder`).

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::Trace;

/// An IMU sample in SI units in the body frame: specific force (m/s^2) and angular rate
/// (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct Imu {
    pub trace: Trace,
    pub time_ns: u64,
    pub accel: [f64; 3],
    pub gyro: [f64; 3],
}

/// A rotor angle sample: `angle` unwrapped (continuous over turns), `velocity` estimated
/// from consecutive samples.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct Encoder {
    pub trace: Trace,
    pub time_ns: u64,
    pub angle: f64,
    pub velocity: f64,
}
