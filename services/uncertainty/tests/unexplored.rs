//! Empty pixels not looked at lately get the information of a surface facing the sensor;
//! empty pixels looked at lately (nothing came back) get none.

mod common;

use aeos_types::UncertaintyProfile;
use aeos_uncertainty::{SensorFov, UncertaintyConfig, UncertaintySampler};
use bytemuck::Zeroable;
use std::f64::consts::{PI, TAU};

const FRAME_NS: u64 = 100_000_000;

fn sampler(unexplored_weight: f64) -> UncertaintySampler {
    let config = UncertaintyConfig {
        view_memory_s: 0.0,
        unexplored_weight,
        unexplored_after_s: 10.0,
        ..UncertaintyConfig::default()
    };
    UncertaintySampler::new(SensorFov::narrow70(), config).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs()
}

#[test]
fn only_directions_not_looked_at_lately_get_the_unexplored_information() {
    // The corner on +x, the lone wall on -x, nothing above or at the sides beyond: plenty
    // of empty pixels, some in every angle's field of view.
    let mut panorama = common::render(&common::corner_and_single_wall());
    let mut plain = sampler(0.0);
    let mut exploring = sampler(1.0);
    let mut reference = Box::new(UncertaintyProfile::zeroed());
    let mut profile = Box::new(UncertaintyProfile::zeroed());

    // First look, at 0: that view is explored, the opposite one is not.
    panorama.time_ns = FRAME_NS;
    plain.sample(&panorama, 0.0, None, &mut reference).unwrap();
    let stats = exploring
        .sample(&panorama, 0.0, None, &mut profile)
        .unwrap();
    assert!(stats.pixels.unexplored > 0);
    assert!(close(profile.values[0], reference.values[0]));
    let opposite = 36;
    assert!(
        profile.values[opposite] < 0.9 * reference.values[opposite],
        "unexplored {} against {}",
        profile.values[opposite],
        reference.values[opposite]
    );
    for s in 0..72 {
        assert!(
            profile.values[s] <= reference.values[s] * (1.0 + 1e-9),
            "{s}"
        );
    }

    // A full turn in 18 frames of 20 deg: every direction looked at, nothing is unexplored.
    let mut angle = 0.0;
    for frame in 2..=19u64 {
        angle += TAU / 18.0;
        panorama.time_ns = frame * FRAME_NS;
        exploring
            .sample(&panorama, angle, None, &mut profile)
            .unwrap();
    }
    panorama.time_ns = 20 * FRAME_NS;
    let stats = exploring.sample(&panorama, PI, None, &mut profile).unwrap();
    assert_eq!(stats.pixels.unexplored, 0);
    plain.sample(&panorama, PI, None, &mut reference).unwrap();
    for s in 0..72 {
        assert!(close(profile.values[s], reference.values[s]), "{s}");
    }

    // Held at pi for 11 s: what lies opposite has not been looked at for longer than
    // unexplored_after_s and counts as unexplored again.
    panorama.time_ns = 20 * FRAME_NS + 11_000_000_000;
    let stats = exploring.sample(&panorama, PI, None, &mut profile).unwrap();
    assert!(stats.pixels.unexplored > 0);
    plain.sample(&panorama, PI, None, &mut reference).unwrap();
    assert!(close(profile.values[0], reference.values[0]));
    assert!(profile.values[opposite] < 0.9 * reference.values[opposite]);
}

#[test]
fn bad_unexplored_settings_are_refused() {
    for (weight, after) in [
        (-1.0, 10.0),
        (f64::NAN, 10.0),
        (1.0, 0.0),
        (1.0, f64::INFINITY),
    ] {
        let config = UncertaintyConfig {
            unexplored_weight: weight,
            unexplored_after_s: after,
            ..UncertaintyConfig::default()
        };
        assert!(
            UncertaintySampler::new(SensorFov::narrow70(), config).is_err(),
            "{weight} {after}"
        );
    }
}
