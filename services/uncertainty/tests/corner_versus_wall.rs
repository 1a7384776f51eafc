//! Angles that see three non-parallel planes are far less uncertain than angles that see
//! one plane.

mod common;

use aeos_types::UncertaintyProfile;
use aeos_uncertainty::{SensorFov, UncertaintyConfig, UncertaintySampler};
use bytemuck::Zeroable;

const STEP_DEGREES: usize = 5;

fn profile_of(fov: SensorFov) -> Box<UncertaintyProfile> {
    let panorama = common::render(&common::corner_and_single_wall());
    let mut sampler = UncertaintySampler::new(fov, UncertaintyConfig::default()).unwrap();
    let mut profile = Box::new(UncertaintyProfile::zeroed());
    sampler.sample(&panorama, 0.0, None, &mut profile).unwrap();
    assert_eq!(profile.len, 72);
    profile
}

/// U at the samples from `first` to `last` degrees (multiples of the 5 deg step).
fn over(profile: &UncertaintyProfile, first: usize, last: usize) -> Vec<f64> {
    (first / STEP_DEGREES..=last / STEP_DEGREES)
        .map(|s| profile.values[s])
        .collect()
}

fn max(values: &[f64]) -> f64 {
    values.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

fn min(values: &[f64]) -> f64 {
    values.iter().copied().fold(f64::INFINITY, f64::min)
}

#[test]
fn narrow70_corner_angles_beat_single_wall_angles() {
    // Looking at 20..70 deg the cone holds the floor and both walls of the corner; at
    // 135..225 deg only the wall x = -3.
    let profile = profile_of(SensorFov::narrow70());
    let corner = over(&profile, 20, 70);
    let single_wall = over(&profile, 135, 225);
    assert!(
        max(&corner) * 1e4 < min(&single_wall),
        "corner {corner:?} single wall {single_wall:?}"
    );
    // One plane leaves three directions (two translations in it, the turn about its
    // normal) to the regularisation alone: U = 3 / regularisation.
    for u in single_wall {
        assert!((u - 3.0).abs() < 0.01, "{u}");
    }
}

#[test]
fn mid360_angles_whose_blind_cap_hides_the_floor_leave_height_free() {
    // The tilted Mid-360 sees most of the sphere, all but a cap above and a cap below; at
    // 235..305 deg the lower cap covers the floor (it lies only on the +x side), so
    // nothing fixes z and U is about 1 / regularisation, against ~1e-5 where all three
    // planes are in view.
    let profile = profile_of(SensorFov::mid360_tilted());
    let all_planes = over(&profile, 60, 180);
    let floor_hidden = over(&profile, 240, 300);
    assert!(
        max(&all_planes) * 1e4 < min(&floor_hidden),
        "all planes {all_planes:?} floor hidden {floor_hidden:?}"
    );
    for u in floor_hidden {
        assert!((u - 1.0).abs() < 0.01, "{u}");
    }
}
