//! Random problems for the tests.

use crate::{LearnedCost, NetworkInput, SplitMix64, DEPTH_INPUTS, STATE_INPUTS};
use aeos_types::UncertaintyProfile;
use bytemuck::Zeroable;
use std::f64::consts::TAU;

pub fn profile(rng: &mut SplitMix64, len: usize) -> UncertaintyProfile {
    let mut p = UncertaintyProfile::zeroed();
    p.theta0 = rng.range(-10.0, 10.0);
    p.delta_theta = TAU / len as f64;
    p.len = len as u32;
    if len <= 36 {
        // Coarse: independent values, the roughest a profile can be.
        for v in &mut p.values[..len] {
            *v = rng.range(0.2, 2.0);
        }
        return p;
    }
    // Fine: what the uncertainty stage produces, smooth in theta because the fields of view
    // of neighbouring angles overlap — a few harmonics plus slope-bounded roughness.
    let harmonics: Vec<(f64, f64)> = (1..=4)
        .map(|h| (rng.range(0.0, 0.4 / h as f64), rng.range(0.0, TAU)))
        .collect();
    for (s, v) in p.values[..len].iter_mut().enumerate() {
        let angle = s as f64 * p.delta_theta;
        let smooth: f64 = harmonics
            .iter()
            .enumerate()
            .map(|(h, &(a, phase))| a * ((h + 1) as f64 * angle + phase).cos())
            .sum();
        *v = 1.0 + smooth + rng.range(-0.5, 0.5) * p.delta_theta;
    }
    p
}

fn log_uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    (lo.ln() + (hi.ln() - lo.ln()) * rng.uniform()).exp()
}

pub fn learned(rng: &mut SplitMix64) -> LearnedCost {
    LearnedCost {
        q_theta: log_uniform(rng, 0.1, 50.0),
        q_omega: log_uniform(rng, 0.1, 5.0),
        q_theta_lin: rng.range(-5.0, 5.0),
        q_omega_lin: rng.range(-5.0, 5.0),
    }
}

pub fn network_input(rng: &mut SplitMix64) -> NetworkInput {
    let mut input = NetworkInput::default();
    for d in input.depth.iter_mut().take(DEPTH_INPUTS) {
        // About a fifth of the pixels empty, the rest anywhere in range.
        *d = if rng.uniform() < 0.2 {
            0.0
        } else {
            rng.uniform() as f32
        };
    }
    for s in input.state.iter_mut().take(STATE_INPUTS) {
        *s = rng.range(-1.0, 1.0) as f32;
    }
    input
}
