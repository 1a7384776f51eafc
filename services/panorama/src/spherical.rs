//! The local map's points in spherical coordinates about the body.

use std::f32::consts::{FRAC_1_PI, PI, TAU};

use crate::angles::fast_atan2;
use crate::simd::{multiversion, Isa};
use crate::BodyFromWorld;

/// Per point, in the body frame: the point, the azimuth `(pi + atan2(y, x)) / (2 pi)` and
/// the polar angle `(pi/2 - asin(z / |p|)) / pi`, both as fractions in [0, 1], and the
/// squared range (infinite for a point not to be projected). One array per quantity, so
/// that the loops vectorise; refilling within the capacity allocates nothing.
///
/// The angles come from [`fast_atan2`] (error below
/// [`FAST_ATAN2_MAX_ERROR`](crate::FAST_ATAN2_MAX_ERROR) = 1.2e-5 rad, a thousandth of a
/// 1-degree bin), the polar angle as `atan2(|(x, y)|, z)`.
#[derive(Debug, Clone, Default)]
pub struct SphericalPoints {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    azimuth: Vec<f32>,
    polar: Vec<f32>,
    range_sq: Vec<f32>,
}

impl SphericalPoints {
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            x: Vec::with_capacity(capacity),
            y: Vec::with_capacity(capacity),
            z: Vec::with_capacity(capacity),
            azimuth: Vec::with_capacity(capacity),
            polar: Vec::with_capacity(capacity),
            range_sq: Vec::with_capacity(capacity),
        }
    }

    pub fn len(&self) -> usize {
        self.azimuth.len()
    }

    pub fn is_empty(&self) -> bool {
        self.azimuth.is_empty()
    }

    pub fn clear(&mut self) {
        for values in self.arrays_mut() {
            values.clear();
        }
    }

    fn arrays_mut(&mut self) -> [&mut Vec<f32>; 6] {
        [
            &mut self.x,
            &mut self.y,
            &mut self.z,
            &mut self.azimuth,
            &mut self.polar,
            &mut self.range_sq,
        ]
    }

    /// The points' x, y and z in the body frame.
    pub fn points_in_body(&self) -> [&[f32]; 3] {
        [&self.x, &self.y, &self.z]
    }

    /// Azimuth fractions in [0, 1].
    pub fn azimuth(&self) -> &[f32] {
        &self.azimuth
    }

    /// Polar-angle fractions in [0, 1] (0 straight up).
    pub fn polar(&self) -> &[f32] {
        &self.polar
    }

    /// Squared ranges, infinite for skipped points.
    pub fn range_sq(&self) -> &[f32] {
        &self.range_sq
    }

    /// Appends `points_in_world` seen from the body; points closer than `min_range_m` (and
    /// at the body) get an infinite range.
    pub fn extend_from_world(
        &mut self,
        points_in_world: &[[f32; 3]],
        body_from_world: &BodyFromWorld,
        min_range_m: f32,
    ) {
        let isa = Isa::detect();
        let min_range_sq = min_range_m * min_range_m;
        let [x, y, z, azimuth, polar, range_sq] = self.grow_by(points_in_world.len());
        world_to_spherical(
            isa,
            points_in_world,
            body_from_world,
            min_range_sq,
            [x, y, z],
            [azimuth, polar, range_sq],
        );
    }

    /// Appends points already in the body frame.
    pub fn extend_from_body(&mut self, points_in_body: &[[f32; 3]], min_range_m: f32) {
        let isa = Isa::detect();
        let min_range_sq = min_range_m * min_range_m;
        let [x, y, z, azimuth, polar, range_sq] = self.grow_by(points_in_body.len());
        body_to_spherical(
            isa,
            points_in_body,
            min_range_sq,
            [x, y, z],
            [azimuth, polar, range_sq],
        );
    }

    /// Lengthens every array by `count` and returns the new parts.
    fn grow_by(&mut self, count: usize) -> [&mut [f32]; 6] {
        let start = self.len();
        for values in self.arrays_mut() {
            values.resize(start + count, 0.0);
        }
        self.arrays_mut().map(|values| &mut values[start..])
    }
}

/// One point's spherical coordinates about the body: the azimuth and polar-angle fractions
/// and the squared range, infinite for a point not to be projected (closer than the
/// minimum range, at the body, or so far that the square overflows).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Spherical {
    pub azimuth: f32,
    pub polar: f32,
    pub range_sq: f32,
}

/// The one definition of a point's spherical coordinates, shared by [`SphericalPoints`]
/// and the builder's fused pass so that both bin every point alike. Branch-free.
#[inline(always)]
pub(crate) fn spherical_of([x, y, z]: [f32; 3], min_range_sq: f32) -> Spherical {
    let horizontal_sq = x * x + y * y;
    let r_sq = horizontal_sq + z * z;
    let kept = (r_sq >= min_range_sq) & (r_sq > 0.0);
    Spherical {
        azimuth: (fast_atan2(y, x) + PI) * (1.0 / TAU),
        polar: fast_atan2(horizontal_sq.sqrt(), z) * FRAC_1_PI,
        range_sq: if kept { r_sq } else { f32::INFINITY },
    }
}

/// Writes one point per output slot (the outputs are as long as `points`).
#[inline(always)]
fn write_spherical(
    points: impl Iterator<Item = [f32; 3]>,
    min_range_sq: f32,
    [x_out, y_out, z_out]: [&mut [f32]; 3],
    [azimuth_out, polar_out, range_sq_out]: [&mut [f32]; 3],
) {
    let outputs = x_out
        .iter_mut()
        .zip(y_out)
        .zip(z_out)
        .zip(azimuth_out)
        .zip(polar_out)
        .zip(range_sq_out);
    for (point, (((((x, y), z), azimuth), polar), range_sq)) in points.zip(outputs) {
        [*x, *y, *z] = point;
        let s = spherical_of(point, min_range_sq);
        (*azimuth, *polar, *range_sq) = (s.azimuth, s.polar, s.range_sq);
    }
}

multiversion! {
    fn world_to_spherical(
        points_in_world: &[[f32; 3]],
        body_from_world: &BodyFromWorld,
        min_range_sq: f32,
        xyz: [&mut [f32]; 3],
        angles_and_range: [&mut [f32]; 3],
    ) {
        let body_from_world = *body_from_world;
        write_spherical(
            points_in_world.iter().map(|&p| body_from_world.apply(p)),
            min_range_sq,
            xyz,
            angles_and_range,
        );
    }
}

multiversion! {
    fn body_to_spherical(
        points_in_body: &[[f32; 3]],
        min_range_sq: f32,
        xyz: [&mut [f32]; 3],
        angles_and_range: [&mut [f32]; 3],
    ) {
        write_spherical(points_in_body.iter().copied(), min_range_sq, xyz, angles_and_range);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn close_points_and_the_origin_are_marked_skipped() {
        let mut points = SphericalPoints::with_capacity(3);
        points.extend_from_body(&[[2.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0; 3]], 0.1);
        assert_eq!(points.range_sq(), &[4.0, f32::INFINITY, f32::INFINITY]);
        assert!((points.azimuth()[0] - 0.5).abs() < 1e-6);
        assert!((points.polar()[0] - 0.5).abs() < 1e-6);
    }
}
