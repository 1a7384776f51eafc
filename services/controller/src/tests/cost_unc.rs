use super::fixtures;
use crate::{CostError, SplitMix64, UncertaintyCost, UncertaintyScale};
use aeos_types::UncertaintyProfile;
use bytemuck::Zeroable;
use proptest::prelude::*;
use std::f64::consts::TAU;

fn profile_of(theta0: f64, values: &[f64]) -> UncertaintyProfile {
    let mut p = UncertaintyProfile::zeroed();
    p.theta0 = theta0;
    p.delta_theta = TAU / values.len() as f64;
    p.len = values.len() as u32;
    p.values[..values.len()].copy_from_slice(values);
    p
}

proptest! {
    #[test]
    fn interpolates_samples_exactly_and_wraps(
        theta0 in -20.0f64..20.0,
        values in prop::collection::vec(0.0f64..100.0, 1..360),
        turns in -5i32..5,
    ) {
        let p = profile_of(theta0, &values);
        let cost = UncertaintyCost::from_profile(&p, UncertaintyScale::Raw, 0.1).unwrap();
        let dtheta = TAU / values.len() as f64;
        for (s, &u) in values.iter().enumerate() {
            let theta = theta0 + s as f64 * dtheta;
            let tolerance = 1e-9 * (1.0 + u);
            prop_assert!((cost.value(theta) - u).abs() <= tolerance, "s {} {} vs {}", s, cost.value(theta), u);
            let wrapped = theta + turns as f64 * TAU;
            prop_assert!((cost.value(wrapped) - u).abs() <= 1e-8 * (1.0 + u));
        }
        // Between samples: the chord, and the same one turn later.
        let s = values.len() / 2;
        let theta = theta0 + (s as f64 + 0.3) * dtheta;
        let chord = values[s] + 0.3 * (values[(s + 1) % values.len()] - values[s]);
        prop_assert!((cost.value(theta) - chord).abs() <= 1e-9 * (1.0 + chord));
        prop_assert!((cost.value(theta + TAU) - cost.value(theta)).abs() <= 1e-9 * (1.0 + chord));
    }

    #[test]
    fn slope_matches_finite_differences_between_knots(
        seed in 0u64..1000,
        len in 2usize..360,
        frac in 0.05f64..0.95,
    ) {
        let mut rng = SplitMix64::new(seed);
        let p = fixtures::profile(&mut rng, len);
        let cost = UncertaintyCost::from_profile(&p, UncertaintyScale::Mean, 0.0).unwrap();
        let dtheta = cost.delta_theta();
        let s = (rng.uniform() * len as f64) as usize % len;
        let theta = p.theta0 + (s as f64 + frac) * dtheta;
        let h = 1e-4 * dtheta;
        let fd = (cost.value(theta + h) - cost.value(theta - h)) / (2.0 * h);
        let slope = cost.slope(theta);
        prop_assert!((fd - slope).abs() <= 1e-6 * (1.0 + slope.abs()), "{} vs {}", fd, slope);
        let knots = cost.knots();
        let expected = (knots[(s + 1) % len] - knots[s]) / dtheta;
        prop_assert!((slope - expected).abs() <= 1e-9 * (1.0 + expected.abs()));
    }

    #[test]
    fn smoothing_is_exact_outside_the_bands_and_c1_across_them(
        seed in 0u64..1000,
        len in 3usize..100,
    ) {
        let mut rng = SplitMix64::new(seed);
        let p = fixtures::profile(&mut rng, len);
        let eta = 0.1;
        let cost = UncertaintyCost::from_profile(&p, UncertaintyScale::Mean, eta).unwrap();
        let dtheta = cost.delta_theta();
        let s = (rng.uniform() * len as f64) as usize % len;
        let knot = p.theta0 + s as f64 * dtheta;
        let outside = knot + rng.range(eta + 1e-3, 1.0 - eta - 1e-3) * dtheta;
        let piece = cost.smoothed(outside);
        prop_assert!((piece.value - cost.value(outside)).abs() < 1e-12 * (1.0 + piece.value));
        prop_assert_eq!(piece.curvature, 0.0);
        for edge in [knot - eta * dtheta, knot + eta * dtheta] {
            let (a, b) = (cost.smoothed(edge - 1e-9), cost.smoothed(edge + 1e-9));
            prop_assert!((a.value - b.value).abs() < 1e-7, "value jump at band edge");
            prop_assert!((a.slope - b.slope).abs() < 1e-5 * (1.0 + a.slope.abs()), "slope jump {} {}", a.slope, b.slope);
        }
        let inside = knot + rng.range(-0.9, 0.9) * eta * dtheta;
        let h = 1e-6 * dtheta;
        let c = cost.smoothed(inside);
        let fd_slope = (cost.smoothed(inside + h).value - cost.smoothed(inside - h).value) / (2.0 * h);
        let fd_curv = (cost.smoothed(inside + h).slope - cost.smoothed(inside - h).slope) / (2.0 * h);
        prop_assert!((fd_slope - c.slope).abs() < 1e-5 * (1.0 + c.slope.abs()));
        prop_assert!((fd_curv - c.curvature).abs() < 1e-5 * (1.0 + c.curvature.abs()));
    }
}

#[test]
fn mean_scaling_gives_mean_one() {
    let p = profile_of(0.0, &[2.0, 4.0, 6.0, 8.0]);
    let cost = UncertaintyCost::from_profile(&p, UncertaintyScale::Mean, 0.0).unwrap();
    for (got, want) in cost.knots().iter().zip([0.4, 0.8, 1.2, 1.6]) {
        assert!((got - want).abs() < 1e-15);
    }
    assert!((cost.scale() - 0.2).abs() < 1e-15);
}

#[test]
fn bad_profiles_are_refused_with_the_field_named() {
    let good = profile_of(0.0, &[1.0; 36]);
    let refuse = |p: &UncertaintyProfile| {
        UncertaintyCost::from_profile(p, UncertaintyScale::Mean, 0.1).unwrap_err()
    };
    let mut p = good;
    p.len = 0;
    assert_eq!(refuse(&p), CostError::Empty);
    let mut p = good;
    p.values[7] = f64::NAN;
    let err = refuse(&p);
    assert!(err.to_string().contains("values[7]"), "{err}");
    let mut p = good;
    p.values[3] = -1.0;
    assert!(matches!(refuse(&p), CostError::BadValue { index: 3, .. }));
    let mut p = good;
    p.len = 18;
    let err = refuse(&p);
    assert!(err.to_string().contains("does not cover 2 pi"), "{err}");
    let mut p = good;
    p.delta_theta = -p.delta_theta;
    assert!(matches!(refuse(&p), CostError::BadSpacing { .. }));
    let mut p = good;
    p.theta0 = f64::INFINITY;
    assert!(refuse(&p).to_string().contains("theta0"));
    let mut p = good;
    p.len = 400;
    assert!(matches!(refuse(&p), CostError::TooLong { len: 400 }));
    let zeros = profile_of(0.0, &[0.0; 8]);
    assert_eq!(refuse(&zeros), CostError::ZeroMean);
    assert!(UncertaintyCost::from_profile(&zeros, UncertaintyScale::Raw, 0.1).is_ok());
    assert!(matches!(
        UncertaintyCost::new(0.5),
        Err(CostError::BadSmoothing(_))
    ));
}
