//! The view memory: the views taken are added to every angle's information, in the world
//! frame, so U rates an angle by what it adds to them.

mod common;

use aeos_types::UncertaintyProfile;
use aeos_uncertainty::{PriorInformation, SensorFov, UncertaintyConfig, UncertaintySampler};
use bytemuck::Zeroable;
use nalgebra::Matrix6;

const FRAME_NS: u64 = 100_000_000;

fn sampler(view_memory_s: f64) -> UncertaintySampler {
    let config = UncertaintyConfig {
        view_memory_s,
        ..UncertaintyConfig::default()
    };
    UncertaintySampler::new(SensorFov::narrow70(), config).unwrap()
}

#[test]
fn the_memory_is_the_faded_average_of_the_views_taken() {
    // Two frames at 180 deg (the lone wall), then the profile at 0.1 s after the second:
    // it must equal a memoryless profile whose prior is that average.
    let mut panorama = common::render(&common::corner_and_single_wall());
    let mut remembering = sampler(0.3);
    let mut profile = Box::new(UncertaintyProfile::zeroed());
    let wall = std::f64::consts::PI;
    let weight = 1.0 / (0.03f64 * 0.03);
    for frame in 0..2u64 {
        panorama.time_ns = frame * FRAME_NS;
        remembering
            .sample(&panorama, wall, None, &mut profile)
            .unwrap();
    }
    let view = remembering.information_at(0).unwrap() * weight;
    let fade = (-0.1f64 / 0.3).exp();
    // First view weight 1 (nothing before), faded, plus (1 - fade) of the second.
    let average = view * fade + view * (1.0 - fade);
    let expected_memory = average * fade;

    panorama.time_ns = 2 * FRAME_NS;
    remembering
        .sample(&panorama, 0.0, None, &mut profile)
        .unwrap();
    let memoryless = sampler(0.0);
    let mut reference = Box::new(UncertaintyProfile::zeroed());
    let mut plain = memoryless;
    let prior = prior_from_information(&expected_memory);
    plain
        .sample(&panorama, 0.0, Some(&prior), &mut reference)
        .unwrap();
    for s in 0..72 {
        let (a, b) = (profile.values[s], reference.values[s]);
        assert!(
            (a - b).abs() <= 1e-9 * b.abs().max(1e-12),
            "{s}: {a} vs {b}"
        );
    }
}

#[test]
fn a_second_look_at_a_lone_wall_gains_nothing_where_it_leaves_the_pose_free() {
    // The wall x = -3 alone fixes x and two turns; the other three directions stay at the
    // regularisation's 1 each, remembered or not. The corner (20..70 deg) gains from it.
    let panorama = common::render(&common::corner_and_single_wall());
    let mut fresh = sampler(0.3);
    let mut before = Box::new(UncertaintyProfile::zeroed());
    fresh.sample(&panorama, 0.0, None, &mut before).unwrap();

    let mut remembering = sampler(0.3);
    let mut after = Box::new(UncertaintyProfile::zeroed());
    let mut scratch = Box::new(UncertaintyProfile::zeroed());
    let mut moved = panorama.clone();
    moved.time_ns = FRAME_NS;
    remembering
        .sample(&panorama, std::f64::consts::PI, None, &mut scratch)
        .unwrap();
    remembering.sample(&moved, 0.0, None, &mut after).unwrap();
    let lone_wall = 36; // 180 deg
    assert!(
        (after.values[lone_wall] - 3.0).abs() < 0.01,
        "{}",
        after.values[lone_wall]
    );
    for s in 4..=14 {
        assert!(after.values[s] < before.values[s], "{s}");
    }
}

/// A prior whose information is `information` (its inverse as a covariance).
fn prior_from_information(information: &Matrix6<f64>) -> PriorInformation {
    let regularised = information + Matrix6::identity() * 1e-12;
    let covariance = regularised.try_inverse().expect("invertible");
    PriorInformation::from_covariance_in_body(&covariance).unwrap()
}
