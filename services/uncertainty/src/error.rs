//! What can go wrong in the uncertainty stage.

use thiserror::Error;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum UncertaintyError {
    #[error("config delta_theta = {0} rad: must be finite and in (0, 2 pi]")]
    InvalidDeltaTheta(f64),
    #[error("config samples = {requested}: a profile holds 1 to {max} samples")]
    InvalidSampleCount { requested: u32, max: usize },
    #[error(
        "config samples = {samples} of delta_theta = {delta_theta} rad span more than one turn"
    )]
    MoreThanOneTurn { samples: u32, delta_theta: f64 },
    #[error("config residual_sigma = {0} m: must be finite and > 0")]
    InvalidResidualSigma(f64),
    #[error("config regularisation = {0}: must be finite and > 0")]
    InvalidRegularisation(f64),
    #[error("rotor angle {0} rad is not finite")]
    NonFiniteRotorAngle(f64),
    #[error("config view_memory_s = {0} s: must be finite and >= 0")]
    InvalidViewMemory(f64),
    #[error("config {field} = {value}: unexplored_weight must be finite and >= 0, unexplored_after_s finite and > 0")]
    InvalidUnexplored { field: &'static str, value: f64 },
    #[error("config normal_smoothing_px = {0}: at most 16")]
    InvalidNormalSmoothing(u32),
    #[error("odometry prior: {0}")]
    InvalidPrior(&'static str),
    #[error("panorama pose: {0}")]
    InvalidPanoramaPose(&'static str),
}
