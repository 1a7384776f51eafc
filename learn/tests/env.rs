//! The closed loop as a training environment: episodes start from the truth inside their
//! window, give the learner's inputs and bounded rewards, end on time, and are the same
//! for the same seed.

use aeos_controller::{ControllerConfig, Policy, NETWORK_INPUTS};
use aeos_learn::env::{EpisodeWindows, TrainingEnv};
use aeos_learn::reward::RewardConfig;
use aeos_pipeline::{ActiveChainConfig, ClosedLoop, ClosedLoopConfig, Start};
use aeos_sim::{FlightPlan, SimConfig};

fn env(seed: u64) -> TrainingEnv {
    env_flying(seed, Policy::Mpc)
}

fn env_flying(seed: u64, policy: Policy) -> TrainingEnv {
    let plan = FlightPlan {
        scene: Some("road-tunnel".to_string()),
        seed: 1,
        ..FlightPlan::default()
    };
    let (scene, trajectory) = plan.load().expect("the road tunnel");
    let sim = SimConfig {
        initial_rotor_speed: 8.0,
        ..SimConfig::default()
    };
    let config = ClosedLoopConfig {
        ingest: aeos_ingest::IngestConfig::default(),
        lio: aeos_lio::odometry::LioConfig::default(),
        active: Some(ActiveChainConfig {
            panorama: aeos_panorama::PanoramaConfig::default(),
            uncertainty: aeos_uncertainty::UncertaintyConfig::default(),
            fov: aeos_uncertainty::SensorFov::of(&sim.sensor),
            controller: ControllerConfig {
                policy,
                ..ControllerConfig::default()
            },
            skip_unread_stages: false,
        }),
        sim,
        start: Start::AtRest,
    };
    let start = trajectory.start_ns();
    let closed_loop = ClosedLoop::new(scene, trajectory, config).expect("closed loop");
    let windows = EpisodeWindows {
        first_start_ns: start + 2_000_000_000,
        last_start_ns: start + 12_000_000_000,
        episode_s: 4.0,
    };
    TrainingEnv::new(closed_loop, windows, RewardConfig::default(), seed).expect("env")
}

/// (reward, done) of every step of one episode flown at a fixed speed.
fn episode(env: &mut TrainingEnv) -> Vec<(f64, bool)> {
    let first = env.reset().expect("reset");
    assert_eq!(first.features.len(), NETWORK_INPUTS);
    assert!(
        first.context.uncertainty.is_some(),
        "C_unc in the observation"
    );
    assert!(
        first.context.warm_start.is_none(),
        "the first solve is cold"
    );
    let mut steps = Vec::new();
    for _ in 0..100 {
        let step = env.step(4.0, &[4.0; 10]).expect("step");
        let r = step.reward;
        assert!((0.0..=1.0).contains(&r.exploration) && (0.0..=1.0).contains(&r.odometry));
        steps.push((r.total, step.done));
        if step.done {
            return steps;
        }
        let next = step
            .observation
            .expect("an observation while the episode goes on");
        assert_eq!(next.context.omega_prev, Some(4.0));
        assert_eq!(next.context.warm_start.as_deref(), Some(&[4.0; 10][..]));
    }
    panic!("a 4 s episode did not end in 100 steps");
}

#[test]
fn episodes_end_on_time_with_bounded_rewards_and_repeat_for_a_seed() {
    let mut a = env(5);
    let first = episode(&mut a);
    // 4 s of 0.1 s periods, less the 1 s warm-up the fallback flies.
    assert!((28..=31).contains(&first.len()), "{} steps", first.len());
    let explored: f64 = first.iter().map(|s| s.0).sum();
    assert!(explored > 0.0, "no reward at all");
    let mut b = env(5);
    assert_eq!(episode(&mut b), first, "same seed, same episode");
    // The next episode of the same environment starts elsewhere.
    assert_ne!(episode(&mut a), first);
}

#[test]
fn a_stored_step_replays_the_policys_mean_exactly() {
    use aeos_controller::{MpcConfig, NeuralCostMap};
    use aeos_learn::{GaussianMpcPolicy, Mlp};
    let mut env = env(9);
    let network = Mlp::from_cost_map(&NeuralCostMap::seeded(3));
    let mut policy = GaussianMpcPolicy::new(
        network,
        aeos_controller::OutputMapping::default(),
        0.0,
        MpcConfig::default(),
    )
    .expect("policy");
    let mut observation = env.reset().expect("reset");
    let mut stored = Vec::new();
    for k in 0..15 {
        let mean = policy
            .evaluate(&observation.features, &observation.context, 0.0)
            .expect("evaluate")
            .mean;
        let action = (mean + 0.5 * ((k % 3) as f64 - 1.0)).clamp(-8.0, 8.0);
        stored.push((observation.clone(), mean));
        let solution = policy.solver().solution().to_vec();
        let step = env.step(action, &solution).expect("step");
        match step.observation {
            Some(next) => observation = next,
            None => break,
        }
    }
    assert!(stored.len() >= 10);
    // Replayed in another order, by a fresh copy of the policy.
    let mut replay = policy.clone();
    for (observation, mean) in stored.iter().rev() {
        let again = replay
            .evaluate(&observation.features, &observation.context, 0.0)
            .expect("evaluate")
            .mean;
        assert_eq!(again, *mean, "the replayed solve differs");
    }
}

#[test]
fn a_rollouts_log_probabilities_are_the_learners() {
    use aeos_controller::{MpcConfig, NeuralCostMap};
    use aeos_learn::ppo::{Ppo, PpoConfig};
    use aeos_learn::rollout::{collect, Actor};
    use aeos_learn::{GaussianMpcPolicy, Mlp};
    let network = Mlp::from_cost_map(&NeuralCostMap::seeded(3));
    let policy = GaussianMpcPolicy::new(
        network,
        aeos_controller::OutputMapping::default(),
        0.0,
        MpcConfig::default(),
    )
    .expect("policy");
    let critic = Mlp::seeded(&[(NETWORK_INPUTS, 8), (8, 1)], 1, 1.0).expect("critic");
    let mut ppo = Ppo::new(policy, critic, PpoConfig::default(), 1);
    let mut actor = Actor {
        env: env(4),
        noise: aeos_controller::SplitMix64::new(2),
    };
    let rollout = collect(&mut [&mut actor], &ppo, 40).expect("rollout");
    assert_eq!(rollout.transitions.len(), 40);
    for (i, t) in rollout.transitions.iter().enumerate() {
        let again = ppo
            .policy
            .evaluate(&t.features, &t.context, t.action)
            .expect("evaluate");
        assert!(
            (again.log_prob - t.log_prob).abs() < 1e-12,
            "transition {i}: {} vs {}",
            again.log_prob,
            t.log_prob
        );
    }
}

#[test]
fn a_reference_policy_flies_its_own_commands_after_the_warm_up() {
    let mut env = env_flying(5, Policy::FixedSlow);
    let slow = ControllerConfig::default().slow_speed;
    env.reset().expect("reset");
    assert_eq!(
        env.last_command(),
        Some(ControllerConfig::default().fast_speed),
        "the warm-up flies the fallback speed"
    );
    let mut steps = 0;
    loop {
        let step = env.step_with_own_policy().expect("step");
        steps += 1;
        if step.done {
            break;
        }
        assert!(steps < 100, "a 4 s episode did not end in 100 steps");
    }
    assert_eq!(env.last_command(), Some(slow), "fixed-slow's own speed");
    let error = env
        .position_error_m()
        .expect("an error at the episode's end");
    assert!(
        error.is_finite() && error < 0.5,
        "a 4 s window from the truth: {error} m"
    );
}

#[test]
fn the_held_out_judgement_flies_the_policys_mean_and_repeats() {
    use aeos_controller::{MpcConfig, NeuralCostMap};
    use aeos_learn::heldout::fly_mean;
    use aeos_learn::{GaussianMpcPolicy, Mlp};
    let policy = GaussianMpcPolicy::new(
        Mlp::from_cost_map(&NeuralCostMap::seeded(3)),
        aeos_controller::OutputMapping::default(),
        0.0,
        MpcConfig::default(),
    )
    .expect("policy");
    let weights = policy.network.params().to_vec();
    let flights: Vec<_> = (0..2)
        .map(|_| {
            let mut env = env(9);
            fly_mean(&mut policy.clone(), &mut env).expect("judged")
        })
        .collect();
    let f = flights[0];
    assert_eq!(flights[0], flights[1], "the same window, the same flight");
    assert!(f.steps >= 20, "{} steps of a 4 s window", f.steps);
    assert!(
        f.ape_m.is_finite() && f.ape_m > 0.0 && f.ape_m < 0.5,
        "APE {} m over 4 s from the truth",
        f.ape_m
    );
    assert!(f.end_error_m.is_finite() && f.mean_abs_action <= 8.0);
    assert_eq!(
        policy.network.params(),
        &weights[..],
        "the weights untouched"
    );
}
