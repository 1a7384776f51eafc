//! PPO on a problem with a known answer: a one-step continuous bandit whose reward
//! -((a - 4) / 4)^2 is best at a rotor speed of 4 rad/s. The policy is the real one (a
//! network's cost map solved by the MPC, without C_unc) on a fixed observation; it starts
//! near 0 rad/s and must learn to move the MPC's first command to 4.

use aeos_controller::{MpcConfig, OutputMapping, SplitMix64};
use aeos_learn::ppo::{gae, Ppo, PpoConfig, Transition};
use aeos_learn::{GaussianMpcPolicy, Mlp, MpcContext};

const BEST: f64 = 4.0;
const OMEGA_MAX: f64 = 8.0;

fn reward(action: f64) -> f64 {
    -((action - BEST) / 4.0).powi(2)
}

#[test]
fn ppo_moves_the_mpc_command_to_the_best_speed_of_a_bandit() {
    let shapes = [(6, 16), (16, 16), (16, 4)];
    let network = Mlp::seeded(&shapes, 1, 0.1).expect("shapes");
    let critic = Mlp::seeded(&[(6, 16), (16, 16), (16, 1)], 2, 0.1).expect("shapes");
    let policy =
        GaussianMpcPolicy::new(network, OutputMapping::default(), 0.0, MpcConfig::default())
            .expect("policy");
    let config = PpoConfig {
        learning_rate: 3e-3,
        final_learning_rate: 3e-4,
        minibatch: 64,
        // The minibatch split over two workers in parallel, as `aeos train` runs it.
        workers: 2,
        ..PpoConfig::default()
    };
    let mut ppo = Ppo::new(policy, critic, config, 7);
    let features = vec![0.5, -0.2, 0.9, 0.1, 0.0, 1.0];
    let context = MpcContext {
        theta: 0.0,
        omega_prev: None,
        uncertainty: None,
        warm_start: None,
    };
    let mut noise = SplitMix64::new(11);
    let updates = 60;
    let mut means = Vec::new();
    for update in 0..updates {
        let mut batch = Vec::new();
        for _ in 0..256 {
            let mean = ppo
                .policy
                .evaluate(&features, &context, 0.0)
                .expect("mean")
                .mean;
            let action = (mean + ppo.policy.sigma() * noise.normal()).clamp(-OMEGA_MAX, OMEGA_MAX);
            let log_prob = ppo.policy.log_density(action, mean);
            let value = ppo.value(&features);
            batch.push(Transition {
                features: features.clone(),
                context: context.clone(),
                action,
                noise_offset: 0.0,
                log_prob,
                value,
                reward: reward(action),
                done: true,
            });
        }
        let (advantages, returns) = gae(&batch, 0.0, 0.99, 0.95);
        ppo.update(
            &batch,
            &advantages,
            &returns,
            update as f64 / updates as f64,
        )
        .expect("update");
        let mean = ppo
            .policy
            .evaluate(&features, &context, 0.0)
            .expect("mean")
            .mean;
        means.push(mean);
    }
    eprintln!("mean command after each update: {means:.2?}");
    eprintln!("sigma at the end: {:.3}", ppo.policy.sigma());
    assert!(
        means[0].abs() < 2.0,
        "starts away from the answer: {}",
        means[0]
    );
    // Within 0.3 rad/s of the answer by a third of the run (it got there in 12 updates of
    // 256 steps when written), and it stays there.
    let first_close = means.iter().position(|m| (m - BEST).abs() < 0.3);
    assert!(
        first_close.is_some_and(|u| u < updates / 3),
        "first within 0.3 at update {first_close:?}"
    );
    let tail = &means[updates - 10..];
    let tail_mean = tail.iter().sum::<f64>() / tail.len() as f64;
    assert!(
        (tail_mean - BEST).abs() < 0.15,
        "ends at {tail_mean} rad/s, not {BEST}"
    );
    assert!(tail.iter().all(|m| (m - BEST).abs() < 0.4), "{tail:?}");
}
