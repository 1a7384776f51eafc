//! One minibatch's gradients, split over workers that run in parallel: each takes a fixed
//! contiguous share of the minibatch with its own copy of the networks and its own gradient
//! buffers, and the shares are summed in worker order, so the result does not depend on
//! the threads the shares ran on.

use rayon::prelude::*;

use crate::mlp::{Activations, Mlp};
use crate::policy::{GaussianMpcPolicy, PolicyError};
use crate::ppo::Transition;

/// A worker's copies and buffers, kept across minibatches.
#[derive(Debug, Clone)]
pub(crate) struct Worker {
    policy: GaussianMpcPolicy,
    critic: Mlp,
    critic_cache: Activations,
    policy_grad: Vec<f64>,
    critic_grad: Vec<f64>,
    sums: Sums,
}

/// What a share adds up.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Sums {
    pub sigma_grad: f64,
    pub kl: f64,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub clipped: usize,
    pub samples: usize,
}

/// The inputs every share reads.
pub(crate) struct Minibatch<'a> {
    pub batch: &'a [Transition],
    pub indices: &'a [usize],
    pub advantages: &'a [f64],
    pub returns: &'a [f64],
    /// Mean and standard deviation of the minibatch's advantages.
    pub advantage_norm: (f64, f64),
    pub clip: f64,
}

impl Worker {
    pub fn new(policy: &GaussianMpcPolicy, critic: &Mlp) -> Self {
        Self {
            policy: policy.clone(),
            critic: critic.clone(),
            critic_cache: Activations::default(),
            policy_grad: vec![0.0; policy.network.params().len()],
            critic_grad: vec![0.0; critic.params().len()],
            sums: Sums::default(),
        }
    }

    fn sync(&mut self, policy: &GaussianMpcPolicy, critic: &Mlp) {
        self.policy
            .network
            .params_mut()
            .copy_from_slice(policy.network.params());
        self.policy.log_sigma = policy.log_sigma;
        self.critic.params_mut().copy_from_slice(critic.params());
        self.policy_grad.fill(0.0);
        self.critic_grad.fill(0.0);
        self.sums = Sums::default();
    }

    fn share(&mut self, m: &Minibatch<'_>, part: &[usize]) -> Result<(), PolicyError> {
        let n = m.indices.len() as f64;
        let (mean_adv, sd_adv) = m.advantage_norm;
        for &i in part {
            let t = &m.batch[i];
            let innovation = t.action - t.noise_offset;
            let evaluation = self.policy.evaluate(&t.features, &t.context, innovation)?;
            let log_ratio = evaluation.log_prob - t.log_prob;
            let ratio = log_ratio.exp();
            self.sums.kl += (ratio - 1.0) - log_ratio;
            let advantage = (m.advantages[i] - mean_adv) / (sd_adv + 1e-8);
            let unclipped = ratio * advantage;
            let bounded = ratio.clamp(1.0 - m.clip, 1.0 + m.clip) * advantage;
            self.sums.policy_loss -= unclipped.min(bounded) / n;
            // The gradient flows only where the unclipped term is the minimum.
            if unclipped <= bounded {
                self.sums.sigma_grad += self.policy.accumulate_gradient(
                    &t.context,
                    innovation,
                    -advantage * ratio / n,
                    &mut self.policy_grad,
                )?;
            } else {
                self.sums.clipped += 1;
            }
            let value = self.critic.forward(&t.features, &mut self.critic_cache)[0];
            let error = value - m.returns[i];
            self.sums.value_loss += 0.5 * error * error / n;
            self.critic
                .backward(&self.critic_cache, &[error / n], &mut self.critic_grad);
            self.sums.samples += 1;
        }
        Ok(())
    }
}

/// The minibatch's gradients into `policy_grad` and `critic_grad` (overwritten), and its
/// sums (kl not yet divided by the count).
pub(crate) fn gradients(
    workers: &mut [Worker],
    policy: &GaussianMpcPolicy,
    critic: &Mlp,
    m: &Minibatch<'_>,
    policy_grad: &mut [f64],
    critic_grad: &mut [f64],
) -> Result<Sums, PolicyError> {
    let share = m.indices.len().div_ceil(workers.len().max(1)).max(1);
    workers
        .par_iter_mut()
        .zip(m.indices.par_chunks(share))
        .try_for_each(|(worker, part)| {
            worker.sync(policy, critic);
            worker.share(m, part)
        })?;
    policy_grad.fill(0.0);
    critic_grad.fill(0.0);
    let mut total = Sums::default();
    let used = m.indices.len().div_ceil(share);
    for worker in &workers[..used] {
        for (g, w) in policy_grad.iter_mut().zip(&worker.policy_grad) {
            *g += w;
        }
        for (g, w) in critic_grad.iter_mut().zip(&worker.critic_grad) {
            *g += w;
        }
        let s = worker.sums;
        total.sigma_grad += s.sigma_grad;
        total.kl += s.kl;
        total.policy_loss += s.policy_loss;
        total.value_loss += s.value_loss;
        total.clipped += s.clipped;
        total.samples += s.samples;
    }
    Ok(total)
}
