//! The high-resolution panorama grid: pixel directions, the pixel of a direction, and
//! rotor angles as column shifts.
//!
//! Pixel (u, v) has its centre at azimuth `(u + 0.5) / W * 2 pi - pi` and elevation
//! `pi/2 - (v + 0.5) / H * pi`, in the body frame; pixels are stored row-major, v down.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use aeos_types::{PANORAMA_HI_HEIGHT, PANORAMA_HI_WIDTH};
use glam::DVec3;

pub const WIDTH: usize = PANORAMA_HI_WIDTH;
pub const HEIGHT: usize = PANORAMA_HI_HEIGHT;
/// Azimuth covered by one column, rad.
pub const COLUMN_WIDTH: f64 = TAU / WIDTH as f64;
/// Elevation covered by one row, rad.
pub const ROW_HEIGHT: f64 = PI / HEIGHT as f64;

/// A pixel counts as seen when its centre lies in the field of view grown by half a pixel:
/// the panorama keeps the nearest return anywhere in the bin, and the sensor returns from a
/// bin as soon as it sees part of it (the Avia-like rosette even dwells on its rim).
pub const PIXEL_MARGIN: f64 = 0.5 * COLUMN_WIDTH;

/// Unit centre directions of all pixels, from per-column and per-row sines and cosines.
#[derive(Debug, Clone)]
pub struct PixelDirections {
    cos_azimuth: [f64; WIDTH],
    sin_azimuth: [f64; WIDTH],
    cos_elevation: [f64; HEIGHT],
    sin_elevation: [f64; HEIGHT],
}

impl PixelDirections {
    pub fn new() -> Self {
        let mut directions = Self {
            cos_azimuth: [0.0; WIDTH],
            sin_azimuth: [0.0; WIDTH],
            cos_elevation: [0.0; HEIGHT],
            sin_elevation: [0.0; HEIGHT],
        };
        for u in 0..WIDTH {
            let azimuth = (u as f64 + 0.5) * COLUMN_WIDTH - PI;
            directions.cos_azimuth[u] = azimuth.cos();
            directions.sin_azimuth[u] = azimuth.sin();
        }
        for v in 0..HEIGHT {
            let elevation = FRAC_PI_2 - (v as f64 + 0.5) * ROW_HEIGHT;
            directions.cos_elevation[v] = elevation.cos();
            directions.sin_elevation[v] = elevation.sin();
        }
        directions
    }

    /// The unit body-frame direction through the centre of pixel (u, v).
    #[inline]
    pub fn direction_in_body(&self, u: usize, v: usize) -> DVec3 {
        let horizontal = self.cos_elevation[v];
        DVec3::new(
            horizontal * self.cos_azimuth[u],
            horizontal * self.sin_azimuth[u],
            self.sin_elevation[v],
        )
    }
}

impl Default for PixelDirections {
    fn default() -> Self {
        Self::new()
    }
}

/// The pixel (u, v) whose bin holds the body-frame direction `direction_in_body` (any
/// length > 0), with the panorama's projection; `None` for a zero or non-finite vector.
pub fn pixel_of_direction(direction_in_body: DVec3) -> Option<(usize, usize)> {
    let length = direction_in_body.length();
    if !(length.is_finite() && length > 0.0) {
        return None;
    }
    let azimuth = direction_in_body.y.atan2(direction_in_body.x);
    let elevation = (direction_in_body.z / length).clamp(-1.0, 1.0).asin();
    let u = ((PI + azimuth) / TAU * WIDTH as f64) as usize;
    let v = ((FRAC_PI_2 - elevation) / PI * HEIGHT as f64) as usize;
    Some((u.min(WIDTH - 1), v.min(HEIGHT - 1)))
}

/// The rotor angle `theta` as a whole number of columns in `0..WIDTH`, rounded to the
/// nearest column (at most half a column, 0.5 deg, off).
pub fn shift_in_columns(theta: f64) -> usize {
    let columns = (theta / COLUMN_WIDTH).round().rem_euclid(WIDTH as f64);
    (columns as usize) % WIDTH
}

/// `theta` wrapped to `[0, 2 pi)`.
pub fn wrap_angle(theta: f64) -> f64 {
    let wrapped = theta.rem_euclid(TAU);
    if wrapped >= TAU {
        0.0
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_centres_project_back_to_their_pixel() {
        let directions = PixelDirections::new();
        for v in 0..HEIGHT {
            for u in 0..WIDTH {
                let d = directions.direction_in_body(u, v);
                assert!((d.length() - 1.0).abs() < 1e-12);
                assert_eq!(pixel_of_direction(d * 3.0), Some((u, v)));
            }
        }
    }

    #[test]
    fn shifts_round_to_the_nearest_column_and_wrap() {
        assert_eq!(shift_in_columns(0.0), 0);
        assert_eq!(shift_in_columns(5f64.to_radians()), 5);
        assert_eq!(shift_in_columns(5.4f64.to_radians()), 5);
        assert_eq!(shift_in_columns(5.6f64.to_radians()), 6);
        assert_eq!(shift_in_columns(-1f64.to_radians()), WIDTH - 1);
        assert_eq!(shift_in_columns(TAU + 2f64.to_radians()), 2);
        assert_eq!(shift_in_columns(359.7f64.to_radians()), 0);
    }

    #[test]
    fn wrap_angle_lands_in_one_turn() {
        for theta in [-7.0, -TAU, -1e-18, 0.0, 1.0, TAU, 20.0] {
            let w = wrap_angle(theta);
            assert!((0.0..TAU).contains(&w), "{theta} -> {w}");
        }
    }
}
