//! The uncertainty stage's core: pose uncertainty over rotor angles from the panorama.
//!
//! For candidate rotor angles `theta_s = theta_0 + s delta_theta`, the high-resolution
//! panorama is cropped to the LiDAR's field of view at `theta_s` ([`SensorFov`]; per pixel
//! in [`mask`]: a pixel is seen when its centre lies in the field of view grown by half a
//! pixel, [`grid::PIXEL_MARGIN`]), each seen pixel gives a point-to-plane constraint
//! `J = [ p x n ; n ]` ([`information`]), and
//! `U(theta_s) = tr((Lambda / sigma^2 + eps I + Sigma_prior^-1)^-1)` ([`UncertaintyConfig`],
//! [`PriorInformation`]).
//!
//! [`UncertaintySampler`] computes all angles of a turn from one pass over the panorama:
//! the rotor turns about the panorama's pole (body z), so the mask at `theta` is the mask
//! at 0 shifted by `theta` in azimuth, rounded to the nearest column (exact at whole
//! degrees, the default 5 deg step is five columns), and `Lambda(theta_s)` is a few
//! prefix-sum differences per row. [`UncertaintySampler::lambda_at`] is the brute-force
//! reference. The LiDAR's few-centimetre mounting offsets are ignored (see [`fov`]).
//!
//! The panorama's normals are averaged over a few pixels first ([`smoothing`]): their
//! noise would otherwise add up to information no surface gives. Optionally, empty pixels
//! not looked at lately count as a surface facing the sensor ([`coverage`]), so that a
//! direction the local map has forgotten is not rated as useless.
//!
//! Bad pixels (NaN or infinite range or normal) are skipped and counted in
//! [`SampleStats`]; they never reach U. An angle that sees nothing gets the finite
//! regularisation bound, and the stats say so.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod config;
pub mod coverage;
pub mod error;
pub mod fov;
pub mod grid;
pub mod information;
pub mod inverse_trace;
pub mod mask;
pub mod pixel;
pub mod prefix;
pub mod prior;
pub mod reference;
pub mod sampler;
pub mod smoothing;
mod stage;
pub mod view_memory;

pub use config::UncertaintyConfig;
pub use coverage::ViewCoverage;
pub use error::UncertaintyError;
pub use fov::SensorFov;
pub use pixel::PixelCounts;
pub use prior::PriorInformation;
pub use sampler::{SampleStats, UncertaintySampler};
pub use stage::UncertaintyStage;
pub use view_memory::ViewMemory;
