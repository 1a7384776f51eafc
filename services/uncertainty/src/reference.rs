//! The brute-force information at one rotor angle: every pixel, the exact per-pixel field
//! of view test, no shift rounding. Slow; the reference for the prefix-sum sampler.

use aeos_types::Panorama;
use nalgebra::Matrix6;

use crate::fov::SensorFov;
use crate::grid::{PixelDirections, HEIGHT, PIXEL_MARGIN, WIDTH};
use crate::information::{add_outer_product, point_to_plane_jacobian, unpack, CHANNELS};
use crate::pixel::{classify_pixel, PixelCounts, PixelSample};

/// `Lambda(theta) = sum J_j J_j^T` over the pixels seen at `theta` (unweighted), and the
/// seen pixels by class.
pub fn lambda_at(
    fov: &SensorFov,
    directions: &PixelDirections,
    panorama: &Panorama,
    theta: f64,
) -> (Matrix6<f64>, PixelCounts) {
    let lidar_from_body = fov.lidar_from_body(theta);
    let mut packed = [0.0; CHANNELS];
    let mut counts = PixelCounts::default();
    for v in 0..HEIGHT {
        for u in 0..WIDTH {
            let direction_in_body = directions.direction_in_body(u, v);
            if !fov.contains_in_lidar(lidar_from_body * direction_in_body, PIXEL_MARGIN) {
                continue;
            }
            let pixel = v * WIDTH + u;
            let sample = classify_pixel(
                panorama.depth_hi[pixel],
                panorama.normal_hi[pixel],
                direction_in_body,
                fov.min_range,
                fov.max_range,
            );
            counts.count(&sample);
            if let PixelSample::Constraint {
                point_in_body,
                normal_in_body,
            } = sample
            {
                add_outer_product(
                    &point_to_plane_jacobian(point_in_body, normal_in_body),
                    &mut packed,
                );
            }
        }
    }
    (unpack(&packed), counts)
}
