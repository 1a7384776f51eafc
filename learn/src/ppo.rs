//! Proximal policy optimisation (Schulman et al. 2017) with the paper's settings:
//! generalised advantage estimation (gamma 0.99, lambda 0.95), the clipped objective (0.2),
//! Adam with a linearly scheduled learning rate, the gradient norm clipped at 0.5, and an
//! early stop of an update's epochs once the approximate KL divergence passes 0.01. The
//! critic is a separate value network on the same features.

use aeos_controller::SplitMix64;

use crate::adam::{clip_scale, global_norm, Adam, AdamConfig};
use crate::minibatch::{gradients, Minibatch, Worker};
use crate::mlp::{Activations, Mlp};
use crate::policy::{GaussianMpcPolicy, MpcContext, PolicyError};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PpoConfig {
    pub gamma: f64,
    pub lambda: f64,
    pub clip: f64,
    /// Passes over each batch at most.
    pub epochs: usize,
    pub minibatch: usize,
    /// The learning rate falls linearly from `learning_rate` to `final_learning_rate` over
    /// the run. The default is 3e-5, not PPO's usual 3e-4: the first layer has 3207
    /// non-negative inputs, so Adam's first step moves all of a hidden unit's weights the
    /// same way and 3e-4 gave an approximate KL of 0.08-0.42 after one minibatch of 64,
    /// against 0.005-0.008 after 5-8 minibatches at 3e-5 (two updates of the full run's
    /// settings each).
    pub learning_rate: f64,
    pub final_learning_rate: f64,
    pub max_grad_norm: f64,
    /// An update stops its epochs once a minibatch's approximate KL exceeds this.
    pub target_kl: f64,
    /// Weight of the Gaussian's entropy in the policy loss.
    pub entropy_coefficient: f64,
    /// Each minibatch's gradients are split over this many workers, run in parallel and
    /// summed in a fixed order: the result depends on this number, not on the machine.
    pub workers: usize,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            epochs: 10,
            minibatch: 64,
            learning_rate: 3e-5,
            final_learning_rate: 0.0,
            max_grad_norm: 0.5,
            target_kl: 0.01,
            entropy_coefficient: 0.0,
            workers: 1,
        }
    }
}

/// One environment step as PPO stores it.
#[derive(Debug, Clone)]
pub struct Transition {
    pub features: Vec<f64>,
    pub context: MpcContext,
    /// The applied (clipped) action.
    pub action: f64,
    /// phi e_{t-1}, the exploration noise's carry-over from the step before (0 for white
    /// noise): the density is of `action - noise_offset`.
    pub noise_offset: f64,
    /// log pi(action) under the policy that acted.
    pub log_prob: f64,
    /// The critic's value of `features` when it acted.
    pub value: f64,
    pub reward: f64,
    /// The episode ended after this step (no bootstrap from the next state).
    pub done: bool,
}

/// GAE over one environment's consecutive transitions, bootstrapped from
/// `next_value` after the last: `(advantages, returns)`.
pub fn gae(
    transitions: &[Transition],
    next_value: f64,
    gamma: f64,
    lambda: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = transitions.len();
    let mut advantages = vec![0.0; n];
    let mut running = 0.0;
    let mut following = next_value;
    for i in (0..n).rev() {
        let t = &transitions[i];
        let keep = if t.done { 0.0 } else { 1.0 };
        let delta = t.reward + gamma * following * keep - t.value;
        running = delta + gamma * lambda * keep * running;
        advantages[i] = running;
        following = t.value;
    }
    let returns = advantages
        .iter()
        .zip(transitions)
        .map(|(a, t)| a + t.value)
        .collect();
    (advantages, returns)
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateStats {
    pub epochs: usize,
    pub minibatches: usize,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
    pub entropy: f64,
    pub learning_rate: f64,
    pub stopped_early: bool,
}

/// The learner: the policy, the critic and their optimisers.
#[derive(Debug, Clone)]
pub struct Ppo {
    pub policy: GaussianMpcPolicy,
    pub critic: Mlp,
    pub config: PpoConfig,
    policy_adam: Adam,
    sigma_adam: Adam,
    critic_adam: Adam,
    critic_cache: Activations,
    rng: SplitMix64,
    workers: Vec<Worker>,
}

impl Ppo {
    pub fn new(policy: GaussianMpcPolicy, critic: Mlp, config: PpoConfig, seed: u64) -> Self {
        let adam = AdamConfig::default();
        Self {
            policy_adam: Adam::new(policy.network.params().len(), adam),
            sigma_adam: Adam::new(1, adam),
            critic_adam: Adam::new(critic.params().len(), adam),
            policy,
            critic,
            config,
            critic_cache: Activations::default(),
            rng: SplitMix64::new(seed),
            workers: Vec::new(),
        }
    }

    /// The optimisers (policy network, log sigma, critic) and the shuffling generator.
    pub fn optimisers(&self) -> [&Adam; 3] {
        [&self.policy_adam, &self.sigma_adam, &self.critic_adam]
    }

    pub fn optimisers_mut(&mut self) -> [&mut Adam; 3] {
        [
            &mut self.policy_adam,
            &mut self.sigma_adam,
            &mut self.critic_adam,
        ]
    }

    pub fn rng_state(&self) -> u64 {
        self.rng.state()
    }

    pub fn set_rng_state(&mut self, state: u64) {
        self.rng = SplitMix64::new(state);
    }

    /// The critic's value of `features`.
    pub fn value(&mut self, features: &[f64]) -> f64 {
        self.critic.forward(features, &mut self.critic_cache)[0]
    }

    /// One PPO update on `batch` with its `advantages` and `returns` (from [`gae`]);
    /// `progress` in [0, 1] sets the scheduled learning rate.
    pub fn update(
        &mut self,
        batch: &[Transition],
        advantages: &[f64],
        returns: &[f64],
        progress: f64,
    ) -> Result<UpdateStats, PolicyError> {
        let c = self.config;
        let learning_rate =
            c.learning_rate + (c.final_learning_rate - c.learning_rate) * progress.clamp(0.0, 1.0);
        let mut stats = UpdateStats {
            learning_rate,
            ..Default::default()
        };
        let mut order: Vec<usize> = (0..batch.len()).collect();
        let mut policy_grad = vec![0.0; self.policy.network.params().len()];
        let mut critic_grad = vec![0.0; self.critic.params().len()];
        let (mut kl_sum, mut clipped, mut samples) = (0.0, 0usize, 0usize);
        let workers = c.workers.max(1);
        if self.workers.len() != workers {
            self.workers = vec![Worker::new(&self.policy, &self.critic); workers];
        }
        'epochs: for _ in 0..c.epochs.max(1) {
            stats.epochs += 1;
            shuffle(&mut order, &mut self.rng);
            for chunk in order.chunks(c.minibatch.max(1)) {
                let minibatch = Minibatch {
                    batch,
                    indices: chunk,
                    advantages,
                    returns,
                    advantage_norm: mean_sd(chunk.iter().map(|&i| advantages[i])),
                    clip: c.clip,
                };
                let sums = gradients(
                    &mut self.workers,
                    &self.policy,
                    &self.critic,
                    &minibatch,
                    &mut policy_grad,
                    &mut critic_grad,
                )?;
                clipped += sums.clipped;
                samples += sums.samples;
                let sigma_grad = sums.sigma_grad - c.entropy_coefficient;
                let kl = sums.kl / chunk.len() as f64;
                kl_sum += kl;
                stats.minibatches += 1;
                stats.policy_loss = sums.policy_loss;
                stats.value_loss = sums.value_loss;
                if kl > c.target_kl {
                    stats.stopped_early = true;
                    break 'epochs;
                }
                let norm = global_norm(&[&policy_grad, &[sigma_grad]]);
                let scale = clip_scale(norm, c.max_grad_norm);
                self.policy_adam.step(
                    self.policy.network.params_mut(),
                    &policy_grad,
                    scale,
                    learning_rate,
                );
                let mut log_sigma = [self.policy.log_sigma];
                self.sigma_adam
                    .step(&mut log_sigma, &[sigma_grad], scale, learning_rate);
                self.policy.log_sigma = log_sigma[0];
                let critic_scale = clip_scale(global_norm(&[&critic_grad]), c.max_grad_norm);
                self.critic_adam.step(
                    self.critic.params_mut(),
                    &critic_grad,
                    critic_scale,
                    learning_rate,
                );
            }
        }
        stats.approx_kl = kl_sum / stats.minibatches.max(1) as f64;
        stats.clip_fraction = clipped as f64 / samples.max(1) as f64;
        stats.entropy = self.policy.entropy();
        Ok(stats)
    }
}

fn mean_sd(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = values.clone().count().max(1) as f64;
    let mean = values.clone().sum::<f64>() / n;
    let var = values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Fisher-Yates with the learner's generator.
fn shuffle(order: &mut [usize], rng: &mut SplitMix64) {
    for i in (1..order.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(reward: f64, value: f64, done: bool) -> Transition {
        Transition {
            features: vec![],
            context: MpcContext {
                theta: 0.0,
                omega_prev: None,
                uncertainty: None,
                warm_start: None,
            },
            action: 0.0,
            noise_offset: 0.0,
            log_prob: 0.0,
            value,
            reward,
            done,
        }
    }

    #[test]
    fn gae_with_lambda_one_is_the_discounted_return_minus_the_value() {
        let steps = [
            step(1.0, 0.5, false),
            step(2.0, 0.2, false),
            step(3.0, 0.1, true),
        ];
        let (advantages, returns) = gae(&steps, 99.0, 0.9, 1.0);
        let g2 = 3.0;
        let g1 = 2.0 + 0.9 * g2;
        let g0 = 1.0 + 0.9 * g1;
        for (got, want) in returns.iter().zip([g0, g1, g2]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert!((advantages[0] - (g0 - 0.5)).abs() < 1e-12);
    }

    #[test]
    fn gae_bootstraps_from_the_next_value_when_the_episode_goes_on() {
        let steps = [step(1.0, 0.0, false)];
        let (advantages, _) = gae(&steps, 10.0, 0.5, 0.95);
        assert!((advantages[0] - (1.0 + 0.5 * 10.0)).abs() < 1e-12);
        // With lambda 0 each advantage is its one-step TD error.
        let steps = [step(1.0, 2.0, false), step(0.0, 4.0, false)];
        let (advantages, _) = gae(&steps, 0.0, 0.5, 0.0);
        assert!((advantages[0] - (1.0 + 0.5 * 4.0 - 2.0)).abs() < 1e-12);
    }
}
