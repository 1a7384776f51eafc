//! One panorama pixel as a point-to-plane constraint, or the reason it is skipped.

use glam::DVec3;

/// What a pixel holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PixelSample {
    /// A surface point and its unit normal, both in the body frame.
    Constraint {
        point_in_body: DVec3,
        normal_in_body: DVec3,
    },
    /// Range 0: nothing seen in this bin.
    Empty,
    /// A range but a zero normal (too few neighbours to fit one).
    WithoutNormal,
    /// NaN or infinite range or normal, or a negative range.
    Invalid,
    /// A range the sensor would not report (blind zone or beyond its reach).
    OutOfRange,
}

/// Reads a pixel: `direction_in_body` is the pixel's unit centre direction. A normal of
/// any finite nonzero length is normalised.
#[inline]
pub fn classify_pixel(
    range: f32,
    normal: [f32; 3],
    direction_in_body: DVec3,
    min_range: f64,
    max_range: f64,
) -> PixelSample {
    match check_pixel(range, normal, min_range, max_range) {
        PixelCheck::Usable {
            range,
            normal,
            length_squared,
        } => PixelSample::Constraint {
            point_in_body: direction_in_body * range,
            normal_in_body: normal * length_squared.sqrt().recip(),
        },
        PixelCheck::Skipped(sample) => sample,
    }
}

/// A pixel's class before its normal is made unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum PixelCheck {
    /// A constraint: its range, its normal as stored and that normal's squared length.
    Usable {
        range: f64,
        normal: DVec3,
        length_squared: f64,
    },
    /// Not a constraint ([`PixelSample::Constraint`] never).
    Skipped(PixelSample),
}

/// The checks of [`classify_pixel`], without the point and the unit normal.
#[inline(always)]
pub(crate) fn check_pixel(
    range: f32,
    normal: [f32; 3],
    min_range: f64,
    max_range: f64,
) -> PixelCheck {
    if range == 0.0 {
        return PixelCheck::Skipped(PixelSample::Empty);
    }
    let normal = DVec3::new(normal[0] as f64, normal[1] as f64, normal[2] as f64);
    if !(range.is_finite() && range > 0.0 && normal.is_finite()) {
        return PixelCheck::Skipped(PixelSample::Invalid);
    }
    let range = range as f64;
    if !(range >= min_range && range <= max_range) {
        return PixelCheck::Skipped(PixelSample::OutOfRange);
    }
    let length_squared = normal.length_squared();
    if length_squared == 0.0 {
        return PixelCheck::Skipped(PixelSample::WithoutNormal);
    }
    PixelCheck::Usable {
        range,
        normal,
        length_squared,
    }
}

/// How many pixels fell in each class.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PixelCounts {
    pub constraints: u32,
    pub empty: u32,
    pub without_normal: u32,
    /// NaN or infinite values (skipped, never propagated).
    pub invalid: u32,
    pub out_of_range: u32,
    /// Empty pixels not looked at lately, which got the unexplored information (a subset
    /// of `empty`).
    pub unexplored: u32,
}

impl PixelCounts {
    #[inline]
    pub fn count(&mut self, sample: &PixelSample) {
        match sample {
            PixelSample::Constraint { .. } => self.constraints += 1,
            PixelSample::Empty => self.empty += 1,
            PixelSample::WithoutNormal => self.without_normal += 1,
            PixelSample::Invalid => self.invalid += 1,
            PixelSample::OutOfRange => self.out_of_range += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_values_are_named_not_propagated() {
        let d = DVec3::X;
        let n = [1.0, 0.0, 0.0];
        let classify = |range: f32, normal: [f32; 3]| classify_pixel(range, normal, d, 0.1, 40.0);
        assert_eq!(classify(0.0, n), PixelSample::Empty);
        assert_eq!(classify(f32::NAN, n), PixelSample::Invalid);
        assert_eq!(classify(f32::INFINITY, n), PixelSample::Invalid);
        assert_eq!(classify(-2.0, n), PixelSample::Invalid);
        assert_eq!(classify(2.0, [f32::NAN, 0.0, 0.0]), PixelSample::Invalid);
        assert_eq!(classify(2.0, [0.0; 3]), PixelSample::WithoutNormal);
        assert_eq!(classify(0.05, n), PixelSample::OutOfRange);
        assert_eq!(classify(41.0, n), PixelSample::OutOfRange);
        assert_eq!(
            classify(2.0, [0.0, 0.0, 3.0]),
            PixelSample::Constraint {
                point_in_body: DVec3::new(2.0, 0.0, 0.0),
                normal_in_body: DVec3::Z,
            }
        );
    }
}
