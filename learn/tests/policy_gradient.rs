//! The full policy gradient, d log pi(a) / d weights through the MPC's solution (implicit
//! function theorem), the output mapping and every layer of the cost-map network, against
//! central finite differences of log pi on random weights and observations.

use aeos_controller::{
    MpcConfig, NeuralCostMap, OutputMapping, SplitMix64, UncertaintyCost, UncertaintyScale,
    NETWORK_INPUTS,
};
use aeos_learn::{GaussianMpcPolicy, Mlp, MpcContext};
use aeos_types::UncertaintyProfile;

fn uncertainty(rng: &mut SplitMix64) -> UncertaintyCost {
    let mut profile: UncertaintyProfile = bytemuck::Zeroable::zeroed();
    profile.theta0 = 0.1;
    profile.len = 36;
    profile.delta_theta = std::f64::consts::TAU / 36.0;
    for v in &mut profile.values[..36] {
        *v = 0.5 + rng.uniform();
    }
    UncertaintyCost::from_profile(&profile, UncertaintyScale::Mean, 0.1).expect("profile")
}

/// Weights, features and a context drawn from `seed`; the solver converged tightly so that
/// finite differences see the solution's derivative and not its tolerance.
fn case(
    seed: u64,
    with_uncertainty: bool,
    noise_correlation: f64,
) -> (GaussianMpcPolicy, Vec<f64>, MpcContext) {
    let mut rng = SplitMix64::new(seed);
    let mut network = Mlp::from_cost_map(&NeuralCostMap::seeded(seed));
    // Spread the heads over their ranges, away from the untrained point.
    for o in 0..4 {
        let i = network.index_of(2, o, 256);
        network.params_mut()[i] = rng.range(-1.5, 1.5);
    }
    let features: Vec<f64> = (0..NETWORK_INPUTS).map(|_| rng.uniform()).collect();
    let mpc = MpcConfig {
        tolerance: 1e-13,
        max_iterations: 400,
        ..MpcConfig::default()
    };
    let policy = GaussianMpcPolicy::new(network, OutputMapping::default(), -0.5, mpc)
        .expect("cost-map network")
        .with_noise_correlation(noise_correlation)
        .expect("correlation in [0, 1)");
    let context = MpcContext {
        theta: rng.range(-3.0, 3.0),
        omega_prev: Some(rng.range(-2.0, 2.0)),
        uncertainty: with_uncertainty.then(|| uncertainty(&mut rng)),
        warm_start: None,
    };
    (policy, features, context)
}

/// The worst relative error over a sample of parameters of every layer and log sigma.
/// With correlated noise the action is the innovation (the action less phi e_{t-1}).
fn worst_relative_error(seed: u64, with_uncertainty: bool, noise_correlation: f64) -> (f64, usize) {
    let (mut policy, features, context) = case(seed, with_uncertainty, noise_correlation);
    let mean = policy
        .evaluate(&features, &context, 0.0)
        .expect("evaluate")
        .mean;
    let action = mean + 0.4;
    policy
        .evaluate(&features, &context, action)
        .expect("evaluate");
    let mut analytic = vec![0.0; policy.network.params().len()];
    let d_log_sigma = policy
        .accumulate_gradient(&context, action, 1.0, &mut analytic)
        .expect("gradient");

    let mut rng = SplitMix64::new(seed ^ 0xABCD);
    let mut checked = Vec::new();
    let shapes = policy.network.shapes().to_vec();
    for (layer, &(inputs, outputs)) in shapes.iter().enumerate() {
        // The largest entries of the layer's gradient, and random ones.
        let mut indices: Vec<usize> = (0..outputs)
            .flat_map(|o| (0..=inputs).map(move |i| (o, i)))
            .map(|(o, i)| policy.network.index_of(layer, o, i))
            .collect();
        indices.sort_by(|&a, &b| analytic[b].abs().total_cmp(&analytic[a].abs()));
        assert!(
            analytic[indices[0]].abs() > 1e-9,
            "layer {layer}: the gradient vanishes, nothing to check"
        );
        checked.extend_from_slice(&indices[..6]);
        for _ in 0..6 {
            checked.push(indices[(rng.next_u64() % indices.len() as u64) as usize]);
        }
    }
    let log_prob = |policy: &mut GaussianMpcPolicy| {
        policy
            .evaluate(&features, &context, action)
            .expect("evaluate")
            .log_prob
    };
    let relative = |a: f64, n: f64| (a - n).abs() / a.abs().max(n.abs()).max(1e-6);
    let mut worst = 0.0f64;
    for &i in &checked {
        let keep = policy.network.params()[i];
        let h = 1e-5 * keep.abs().max(1.0);
        policy.network.params_mut()[i] = keep + h;
        let up = log_prob(&mut policy);
        policy.network.params_mut()[i] = keep - h;
        let down = log_prob(&mut policy);
        policy.network.params_mut()[i] = keep;
        let numeric = (up - down) / (2.0 * h);
        worst = worst.max(relative(analytic[i], numeric));
    }
    let keep = policy.log_sigma;
    let h = 1e-6;
    policy.log_sigma = keep + h;
    let up = log_prob(&mut policy);
    policy.log_sigma = keep - h;
    let down = log_prob(&mut policy);
    policy.log_sigma = keep;
    worst = worst.max(relative(d_log_sigma, (up - down) / (2.0 * h)));
    (worst, checked.len() + 1)
}

#[test]
fn the_policy_gradient_through_the_mpc_matches_finite_differences_in_every_layer() {
    for (seed, with_uncertainty, phi) in [
        (1, true, 0.0),
        (2, true, 0.0),
        (3, false, 0.0),
        (4, true, 0.9),
    ] {
        let (worst, count) = worst_relative_error(seed, with_uncertainty, phi);
        eprintln!(
            "seed {seed}, C_unc {with_uncertainty}, noise correlation {phi}: {count} parameters, worst relative error {worst:.2e}"
        );
        assert!(
            worst < 1e-4,
            "seed {seed}: worst relative error {worst:.2e}"
        );
    }
}
