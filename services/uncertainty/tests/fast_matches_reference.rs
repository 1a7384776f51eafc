//! The prefix-sum sampler's Lambda equals the brute-force `lambda_at` at every sample angle
//! where the shift is a whole number of columns (whole degrees), for both sensors.

mod common;

use aeos_types::{Panorama, UncertaintyProfile};
use aeos_uncertainty::grid::{COLUMN_WIDTH, HEIGHT, WIDTH};
use aeos_uncertainty::{SensorFov, UncertaintyConfig, UncertaintySampler};
use bytemuck::Zeroable;
use nalgebra::Matrix6;
use proptest::prelude::*;

const TOLERANCE: f64 = 1e-10;

fn relative_difference(fast: &Matrix6<f64>, reference: &Matrix6<f64>) -> f64 {
    (fast - reference).norm() / reference.norm().max(1e-300)
}

fn sensors() -> [SensorFov; 2] {
    [SensorFov::mid360_tilted(), SensorFov::narrow70()]
}

fn sampler(fov: SensorFov, degrees_step: u32, samples: u32) -> UncertaintySampler {
    let config = UncertaintyConfig {
        delta_theta: (degrees_step as f64).to_radians(),
        samples,
        // The reference takes each pixel's own normal.
        normal_smoothing_px: 0,
        ..UncertaintyConfig::default()
    };
    UncertaintySampler::new(fov, config).unwrap()
}

/// Runs the sampler from `theta0_degrees` and compares samples `which` with the reference
/// at their exact angles; returns the worst relative difference.
fn worst_difference(
    sampler: &mut UncertaintySampler,
    panorama: &Panorama,
    theta0_degrees: f64,
    which: impl Iterator<Item = usize>,
) -> f64 {
    let mut profile = Box::new(UncertaintyProfile::zeroed());
    let theta0 = theta0_degrees.to_radians();
    sampler
        .sample(panorama, theta0, None, &mut profile)
        .unwrap();
    let mut worst: f64 = 0.0;
    for s in which {
        let theta = theta0 + s as f64 * sampler.config().delta_theta;
        let fast = sampler.information_at(s).unwrap();
        let reference = sampler.lambda_at(panorama, theta);
        assert!(reference.norm() > 0.0, "sample {s} sees nothing");
        worst = worst.max(relative_difference(&fast, &reference));
    }
    worst
}

#[test]
fn every_default_sample_matches_for_three_scenes_and_both_sensors() {
    let scenes = [
        common::render(&common::cluttered_room()),
        common::render(&common::corner_and_single_wall()),
        common::render(&common::tunnel()),
    ];
    for fov in sensors() {
        let mut sampler = sampler(fov, 5, 72);
        for (k, panorama) in scenes.iter().enumerate() {
            for theta0 in [0.0, 17.0, 123.0, 359.0, -40.0, 725.0] {
                if k == 1 && fov == SensorFov::narrow70() {
                    continue; // the narrow cone sees nothing of this scene at some angles
                }
                let worst = worst_difference(&mut sampler, panorama, theta0, 0..72);
                eprintln!(
                    "{fov:?} scene {k} theta0 {theta0}: worst relative difference {worst:.1e}"
                );
                assert!(
                    worst < TOLERANCE,
                    "{fov:?} scene {k} theta0 {theta0}: {worst:e}"
                );
            }
        }
    }
}

#[test]
fn one_degree_steps_match_over_a_full_turn() {
    let panorama = common::render(&common::cluttered_room());
    for fov in sensors() {
        let mut sampler = sampler(fov, 1, 360);
        let worst = worst_difference(&mut sampler, &panorama, 3.0, 0..360);
        assert!(worst < TOLERANCE, "{fov:?}: {worst:e}");
    }
}

#[test]
fn a_fractional_angle_uses_the_nearest_column() {
    let panorama = common::render(&common::cluttered_room());
    for fov in sensors() {
        let mut sampler = sampler(fov, 5, 72);
        let mut profile = Box::new(UncertaintyProfile::zeroed());
        let theta0 = 10.3f64.to_radians();
        sampler
            .sample(&panorama, theta0, None, &mut profile)
            .unwrap();
        assert!((profile.theta0 - theta0).abs() < 1e-15);
        for s in 0..72 {
            let rounded = (10 + 5 * s) as f64 * COLUMN_WIDTH;
            let reference = sampler.lambda_at(&panorama, rounded);
            let fast = sampler.information_at(s).unwrap();
            assert!(
                relative_difference(&fast, &reference) < TOLERANCE,
                "{fov:?} {s}"
            );
        }
    }
}

/// Random ranges (some beyond 40 m, some in the blind zone) and random normals, a few
/// empty, zero-normal or NaN pixels.
fn random_panorama(seed: u64) -> Box<Panorama> {
    let mut state = seed | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut panorama = common::empty_panorama();
    for pixel in 0..WIDTH * HEIGHT {
        let kind = next();
        let range = 0.05 + 45.0 * next();
        let normal = [next() - 0.5, next() - 0.5, next() - 0.5];
        panorama.depth_hi[pixel] = match kind {
            k if k < 0.1 => 0.0,
            k if k < 0.11 => f32::NAN,
            _ => range as f32,
        };
        panorama.normal_hi[pixel] = if kind > 0.98 {
            [0.0; 3]
        } else {
            normal.map(|c| c as f32)
        };
    }
    panorama
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn random_panoramas_match_at_whole_degrees(
        seed in any::<u64>(),
        theta0 in -360i32..720,
        step in 1u32..=12,
        narrow in any::<bool>(),
        picks in proptest::collection::vec(0usize..360, 6),
    ) {
        let panorama = random_panorama(seed);
        let fov = if narrow { SensorFov::narrow70() } else { SensorFov::mid360_tilted() };
        let samples = 360 / step;
        let mut sampler = sampler(fov, step, samples);
        let worst = worst_difference(
            &mut sampler,
            &panorama,
            theta0 as f64,
            picks.into_iter().map(|p| p % samples as usize),
        );
        prop_assert!(worst < TOLERANCE, "{worst:e}");
    }
}
