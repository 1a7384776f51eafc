use aeos_isa::Isa;

use super::fixtures;
use crate::{DotKernel, NeuralCostMap, SplitMix64};

/// Largest errors of the compact network against the f32 reference.
#[derive(Debug, Default)]
struct Errors {
    raw: f32,
    quadratic_relative: f64,
    linear_over_scale: f64,
}

#[test]
fn compact_network_stays_close_to_f32() {
    let mut rng = SplitMix64::new(1234);
    let mut worst = Errors::default();
    for seed in 1..=4 {
        let network = NeuralCostMap::seeded(seed);
        let compact = network.compact();
        assert!(
            compact.size_bytes() < 1_000_000,
            "{} bytes",
            compact.size_bytes()
        );
        let scale = network.mapping().lin_scale as f64;
        for _ in 0..100 {
            let input = fixtures::network_input(&mut rng);
            let (exact, fast) = (network.infer_raw(&input), compact.infer_raw(&input));
            for (a, b) in exact.iter().zip(&fast) {
                worst.raw = worst.raw.max((a - b).abs());
            }
            let (exact, fast) = (network.infer(&input), compact.infer(&input));
            for (a, b) in [(exact.q_theta, fast.q_theta), (exact.q_omega, fast.q_omega)] {
                worst.quadratic_relative = worst.quadratic_relative.max((a - b).abs() / a);
            }
            for (a, b) in [
                (exact.q_theta_lin, fast.q_theta_lin),
                (exact.q_omega_lin, fast.q_omega_lin),
            ] {
                worst.linear_over_scale = worst.linear_over_scale.max((a - b).abs() / scale);
            }
        }
    }
    eprintln!("compact vs f32, 400 random inputs on 4 seeded networks: {worst:?}");
    // Measured 0.018, 6.4% and 1.6% (seeds 1-4, 400 inputs); the relative error of
    // q_theta, q_omega is 0.064 in ln q, 0.5% of the 13.8 of ln(q_max / q_min).
    assert!(worst.raw < 0.03, "{worst:?}");
    assert!(worst.quadratic_relative < 0.10, "{worst:?}");
    assert!(worst.linear_over_scale < 0.025, "{worst:?}");
}

#[test]
fn every_kernel_gives_the_same_outputs() {
    let mut rng = SplitMix64::new(7);
    let network = NeuralCostMap::seeded(9);
    let reference = network.compact().with_isa(Isa::baseline());
    assert_eq!(reference.kernel(), DotKernel::SCALAR);
    for isa in Isa::all_available() {
        let compact = network.compact().with_isa(isa);
        let kernel = compact.kernel();
        for _ in 0..10 {
            let input = fixtures::network_input(&mut rng);
            assert_eq!(
                compact.infer_raw(&input),
                reference.infer_raw(&input),
                "{isa:?} {kernel:?}"
            );
        }
    }
}
