//! The panorama stage: a sliding local map of registered scans -> panoramic depth maps
//! centred on the body, high-resolution (360 x 180, with surface normals) for the
//! uncertainty stage and 80 x 40 for the network.
//!
//! [`PanoramaBuilder`] owns a [`LocalMap`] (recent [`RegisteredScan`](aeos_types::RegisteredScan)s
//! in the world frame, bounded in time and size) and writes a whole
//! [`Panorama`](aeos_types::Panorama) in place: the map's points are seen from the body
//! ([`BodyFromWorld`]) in spherical coordinates ([`SphericalPoints`], computed once),
//! [`project`]ed onto each [`Grid`] (one routine for both sizes; each pixel keeps its
//! shortest-range point, a [`Nearest`]), and [`estimate_normals`] works on the
//! high-resolution pixels' points ([`PixelPoints`]). Nothing is allocated per scan or per
//! build.
//!
//! Pixel (u, v) of a W x H grid holds the points with
//! `u = floor((pi + atan2(y, x)) / (2 pi) * W)` and `v = floor((pi/2 - asin(z / |p|)) / pi * H)`,
//! row-major, 0 where nothing was seen.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

mod angles;
mod binning;
mod builder;
mod config;
mod error;
mod local_map;
mod normals;
mod pixel_points;
mod pose;
mod projection;
mod simd;
mod spherical;
mod stage;

pub use angles::{fast_atan2, FAST_ATAN2_MAX_ERROR};
pub use builder::{BuildStats, PanoramaBuilder};
pub use config::{PanoramaConfig, MAX_POINTS_MAX};
pub use error::PanoramaError;
pub use local_map::{LocalMap, LocalMapCounters, PushOutcome};
pub use normals::estimate_normals;
pub use pixel_points::PixelPoints;
pub use pose::{validated, BodyFromWorld};
pub use projection::{project, write_depth, Grid, Nearest};
pub use spherical::SphericalPoints;
pub use stage::PanoramaStage;
