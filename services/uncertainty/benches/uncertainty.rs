//! Uncertainty-sampler benchmark: a full 360 x 180 panorama of a tunnel (3 m radius along
//! x, closed 25 m ahead and behind, so every pixel holds a return), 72 angles at 5 deg, one
//! thread; per sensor, time `UncertaintySampler::sample` and print p50/p99/max in ms, with
//! the default config and then without averaging the normals.
//!
//! Run: `cargo bench -p aeos-uncertainty --bench uncertainty`

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use aeos_testkit::Percentiles;
use aeos_types::UncertaintyProfile;
use aeos_uncertainty::{SensorFov, UncertaintyConfig, UncertaintySampler};
use bytemuck::Zeroable;

const WARMUP: usize = 50;
const ITERATIONS: usize = 2_000;
const REFERENCE_ITERATIONS: usize = 20;

fn report(label: &str, ms: Vec<f64>) {
    let s = Percentiles::from_ms(ms).ms();
    println!(
        "{label}: p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms",
        s.p50, s.p99, s.max
    );
}

fn main() {
    let panorama = common::render(&common::tunnel());
    let mut profile = Box::new(UncertaintyProfile::zeroed());
    for (name, fov) in [
        ("mid360-tilted", SensorFov::mid360_tilted()),
        ("narrow70", SensorFov::narrow70()),
    ] {
        let Ok(mut sampler) = UncertaintySampler::new(fov, UncertaintyConfig::default()) else {
            panic!("default config refused");
        };
        let mut checksum = 0.0;
        let mut sample_ms = Vec::with_capacity(ITERATIONS);
        let mut constraints = 0;
        for i in 0..WARMUP + ITERATIONS {
            let rotor_angle = 0.013 * i as f64;
            let t = Instant::now();
            let stats = sampler.sample(&panorama, rotor_angle, None, &mut profile);
            let elapsed = t.elapsed().as_secs_f64() * 1e3;
            let Ok(stats) = stats else {
                panic!("sample failed");
            };
            constraints = stats.pixels.constraints;
            checksum += profile.values[..profile.len as usize].iter().sum::<f64>();
            if i >= WARMUP {
                sample_ms.push(elapsed);
            }
        }
        println!(
            "{name}: {} seen rows, {} pixels seen per angle, {constraints} constraints per panorama",
            sampler.mask().row_count(),
            sampler.mask().seen_pixels()
        );
        report(
            &format!("{name} sample, 72 angles, full panorama"),
            sample_ms,
        );

        let mut reference_ms = Vec::with_capacity(REFERENCE_ITERATIONS);
        for i in 0..REFERENCE_ITERATIONS {
            let t = Instant::now();
            let lambda = sampler.lambda_at(&panorama, 0.1 * i as f64);
            reference_ms.push(t.elapsed().as_secs_f64() * 1e3);
            checksum += lambda.trace();
        }
        report(
            &format!("{name} brute-force lambda_at, ONE angle (reference)"),
            reference_ms,
        );
        println!("{name}: checksum {checksum:.6e}");

        // Side by side: the same without averaging the normals first.
        let config = UncertaintyConfig {
            normal_smoothing_px: 0,
            ..UncertaintyConfig::default()
        };
        let Ok(mut plain) = UncertaintySampler::new(fov, config) else {
            panic!("config without smoothing refused");
        };
        let mut plain_ms = Vec::with_capacity(ITERATIONS);
        for i in 0..WARMUP + ITERATIONS {
            let t = Instant::now();
            let stats = plain.sample(&panorama, 0.013 * i as f64, None, &mut profile);
            let elapsed = t.elapsed().as_secs_f64() * 1e3;
            if stats.is_err() {
                panic!("sample failed");
            }
            if i >= WARMUP {
                plain_ms.push(elapsed);
            }
        }
        report(
            &format!("{name} sample, 72 angles, normals not averaged (normal_smoothing_px = 0)"),
            plain_ms,
        );
    }
}
