//! Fast, branch-free arctangent for the projection.

use std::f32::consts::{FRAC_PI_2, PI};

/// Bound on `|fast_atan2(y, x) - atan2(y, x)|` in radians (Abramowitz & Stegun 4.4.49 gives
/// 1e-5 for the polynomial; the margin covers f32 rounding). A 1-degree bin is 1.7e-2 rad,
/// so this is under 1/1000 of a high-resolution pixel. Checked by a test.
pub const FAST_ATAN2_MAX_ERROR: f32 = 1.2e-5;

// Abramowitz & Stegun 4.4.49: atan(a) for |a| <= 1, odd polynomial of degree 9.
const A1: f32 = 0.999_866;
const A3: f32 = -0.330_299_5;
const A5: f32 = 0.180_141;
const A7: f32 = -0.085_133;
const A9: f32 = 0.020_835_1;

/// `atan2(y, x)` in `[-pi, pi]` within [`FAST_ATAN2_MAX_ERROR`]; 0 for (0, 0). Written
/// without branches so that the projection loop vectorises.
#[inline(always)]
pub fn fast_atan2(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let ay = y.abs();
    let ratio = ax.min(ay) / ax.max(ay).max(f32::MIN_POSITIVE);
    let s = ratio * ratio;
    let atan_ratio = ratio * (A1 + s * (A3 + s * (A5 + s * (A7 + s * A9))));
    let first_octant = if ay > ax {
        FRAC_PI_2 - atan_ratio
    } else {
        atan_ratio
    };
    let half_plane = if x < 0.0 {
        PI - first_octant
    } else {
        first_octant
    };
    half_plane.copysign(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atan2_error_is_below_the_stated_bound_over_the_circle() {
        let mut max_error = 0.0f64;
        let steps = 200_000;
        for i in 0..=steps {
            let angle = -std::f64::consts::PI + std::f64::consts::TAU * i as f64 / steps as f64;
            for radius in [1e-3, 1.0, 37.0, 1e4] {
                let (y, x) = ((radius * angle.sin()) as f32, (radius * angle.cos()) as f32);
                let exact = (y as f64).atan2(x as f64);
                let mut error = (fast_atan2(y, x) as f64 - exact).abs();
                // -pi and pi are the same direction.
                error = error.min((error - std::f64::consts::TAU).abs());
                max_error = max_error.max(error);
            }
        }
        assert!(
            max_error < FAST_ATAN2_MAX_ERROR as f64,
            "max error {max_error:e} rad"
        );
        assert!(
            max_error > 1e-6,
            "bound should be tight: max error {max_error:e} rad"
        );
    }

    #[test]
    fn fast_atan2_axes_and_origin() {
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
        assert_eq!(fast_atan2(0.0, 1.0), 0.0);
        assert!((fast_atan2(1.0, 0.0) - FRAC_PI_2).abs() < 1e-6);
        assert!((fast_atan2(-1.0, 0.0) + FRAC_PI_2).abs() < 1e-6);
        assert!((fast_atan2(0.0, -1.0) - PI).abs() < 1e-6);
    }
}
