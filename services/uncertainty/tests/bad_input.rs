//! Bad input: NaN pixels are skipped and counted, an empty panorama gives the finite
//! regularisation bound and says so, a NaN rotor angle or a bad config is an error.

mod common;

use aeos_types::{UncertaintyProfile, UNCERTAINTY_MAX_SAMPLES};
use aeos_uncertainty::grid::WIDTH;
use aeos_uncertainty::{
    PriorInformation, SensorFov, UncertaintyConfig, UncertaintyError, UncertaintySampler,
};
use bytemuck::Zeroable;
use nalgebra::Matrix6;

/// Without the view memory, so that each call stands alone (`view_memory.rs` tests it).
fn default_sampler(fov: SensorFov) -> UncertaintySampler {
    let config = UncertaintyConfig {
        view_memory_s: 0.0,
        ..UncertaintyConfig::default()
    };
    UncertaintySampler::new(fov, config).unwrap()
}

#[test]
fn nan_pixels_are_skipped_and_counted() {
    let clean = common::render(&common::cluttered_room());
    let mut holed = clean.clone();
    let mut dirty = clean.clone();
    // Every 7th pixel of row 90 (the horizon, seen by both sensors) and of row 60.
    let mut spoiled = 0;
    for v in [60usize, 90] {
        for u in (0..WIDTH).step_by(7) {
            let pixel = v * WIDTH + u;
            if spoiled % 2 == 0 {
                dirty.depth_hi[pixel] = f32::NAN;
            } else {
                dirty.normal_hi[pixel][1] = f32::NAN;
            }
            holed.depth_hi[pixel] = 0.0;
            spoiled += 1;
        }
    }
    for fov in [SensorFov::mid360_tilted(), SensorFov::narrow70()] {
        let mut sampler = default_sampler(fov);
        let mut from_dirty = Box::new(UncertaintyProfile::zeroed());
        let mut from_holed = Box::new(UncertaintyProfile::zeroed());
        let dirty_stats = sampler.sample(&dirty, 0.0, None, &mut from_dirty).unwrap();
        let holed_stats = sampler.sample(&holed, 0.0, None, &mut from_holed).unwrap();
        assert_eq!(dirty_stats.pixels.invalid, spoiled, "{fov:?}");
        assert_eq!(holed_stats.pixels.invalid, 0);
        for s in 0..72 {
            assert!(from_dirty.values[s].is_finite());
            assert_eq!(from_dirty.values[s], from_holed.values[s], "{fov:?} {s}");
        }
    }
}

#[test]
fn an_empty_panorama_gives_the_regularisation_bound_and_says_so() {
    let empty = common::empty_panorama();
    let config = UncertaintyConfig::default();
    for fov in [SensorFov::mid360_tilted(), SensorFov::narrow70()] {
        let mut sampler = default_sampler(fov);
        let mut profile = Box::new(UncertaintyProfile::zeroed());
        profile.values = [7.0; UNCERTAINTY_MAX_SAMPLES];
        let stats = sampler.sample(&empty, 1.0, None, &mut profile).unwrap();
        assert!(stats.regularisation_only());
        assert_eq!(stats.angles_without_constraints, 72);
        assert_eq!(stats.most_constraints, 0);
        assert_eq!(stats.pixels.constraints, 0);
        assert_eq!(stats.factorisation_failures, 0);
        assert!(stats.pixels.empty > 0);
        for s in 0..72 {
            let expected = 6.0 / config.regularisation;
            assert!(
                (profile.values[s] - expected).abs() < 1e-12,
                "{}",
                profile.values[s]
            );
        }
        assert!(profile.values[72..].iter().all(|&v| v == 0.0));
        assert_eq!(profile.len, 72);
    }
}

#[test]
fn a_real_scene_is_not_regularisation_only() {
    let panorama = common::render(&common::tunnel());
    let mut sampler = default_sampler(SensorFov::mid360_tilted());
    let mut profile = Box::new(UncertaintyProfile::zeroed());
    let stats = sampler.sample(&panorama, 0.0, None, &mut profile).unwrap();
    assert!(!stats.regularisation_only());
    assert_eq!(stats.angles_without_constraints, 0);
    assert!(stats.fewest_constraints > 1000, "{stats:?}");
}

#[test]
fn a_prior_only_lowers_u_and_bounds_an_empty_view() {
    let room = common::render(&common::cluttered_room());
    let empty = common::empty_panorama();
    let prior =
        PriorInformation::from_covariance_in_body(&Matrix6::from_diagonal_element(1e-2)).unwrap();
    let mut sampler = default_sampler(SensorFov::narrow70());
    let (mut without, mut with) = (
        Box::new(UncertaintyProfile::zeroed()),
        Box::new(UncertaintyProfile::zeroed()),
    );
    sampler.sample(&room, 0.4, None, &mut without).unwrap();
    sampler.sample(&room, 0.4, Some(&prior), &mut with).unwrap();
    for s in 0..72 {
        assert!(with.values[s] < without.values[s], "{s}");
    }
    sampler
        .sample(&empty, 0.4, Some(&prior), &mut with)
        .unwrap();
    let bound = 6.0 / (UncertaintyConfig::default().regularisation + 100.0);
    assert!((with.values[0] - bound).abs() < 1e-12);
}

#[test]
fn a_nan_rotor_angle_is_an_error_and_angles_wrap() {
    let panorama = common::render(&common::tunnel());
    let mut sampler = default_sampler(SensorFov::narrow70());
    let mut profile = Box::new(UncertaintyProfile::zeroed());
    assert!(matches!(
        sampler.sample(&panorama, f64::NAN, None, &mut profile),
        Err(UncertaintyError::NonFiniteRotorAngle(_))
    ));
    let mut wrapped = Box::new(UncertaintyProfile::zeroed());
    sampler.sample(&panorama, 0.5, None, &mut profile).unwrap();
    sampler
        .sample(
            &panorama,
            0.5 - 3.0 * std::f64::consts::TAU,
            None,
            &mut wrapped,
        )
        .unwrap();
    assert!((wrapped.theta0 - 0.5).abs() < 1e-12);
    assert_eq!(wrapped.values, profile.values);
}

#[test]
fn bad_configs_are_refused_at_construction() {
    let fov = SensorFov::mid360_tilted();
    let bad_step = UncertaintyConfig {
        delta_theta: f64::NAN,
        ..UncertaintyConfig::default()
    };
    assert!(matches!(
        UncertaintySampler::new(fov, bad_step),
        Err(UncertaintyError::InvalidDeltaTheta(_))
    ));
    let too_many = UncertaintyConfig {
        samples: 361,
        delta_theta: 0.5f64.to_radians(),
        ..UncertaintyConfig::default()
    };
    assert!(matches!(
        UncertaintySampler::new(fov, too_many),
        Err(UncertaintyError::InvalidSampleCount { requested: 361, .. })
    ));
}
