use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::{Trace, UNCERTAINTY_MAX_SAMPLES};

/// Pose uncertainty over rotor angles (`control/uncertainty`): `values[s]` is
/// `U(theta_0 + s * delta_theta)` for `s < len`.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct UncertaintyProfile {
    pub trace: Trace,
    pub time_ns: u64,
    pub theta0: f64,
    pub delta_theta: f64,
    pub len: u32,
    pub _reserved: u32,
    pub values: [f64; UNCERTAINTY_MAX_SAMPLES],
}

/// Which policy produced a motor command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum PolicyId {
    FixedSlow = 0,
    FixedFast = 1,
    Random = 2,
    Mpc = 3,
    NnOnly = 4,
    Aeos = 5,
}

/// The rotor angular velocity command (`control/motor`).
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct MotorCommand {
    pub trace: Trace,
    pub time_ns: u64,
    pub angular_velocity: f64,
    /// A [`PolicyId`] as `u32`.
    pub policy: u32,
    pub _reserved: u32,
}
