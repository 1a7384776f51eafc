//! Experience from several environments at once, one per rayon thread: each actor flies
//! fresh episodes with a copy of the current policy and critic, and its transitions get
//! their advantages from its own episodes. Each rollout starts new episodes, so that a
//! checkpoint between updates holds the whole state of training.

use aeos_controller::SplitMix64;
use rayon::prelude::*;

use crate::env::{EnvError, Observation, TrainingEnv};
use crate::exploration::CorrelatedNoise;
use crate::policy::PolicyError;
use crate::ppo::{gae, Ppo, Transition};

#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    #[error("environment {actor}: {source}")]
    Env {
        actor: usize,
        #[source]
        source: EnvError,
    },
    #[error("policy in environment {actor}: {source}")]
    Policy {
        actor: usize,
        #[source]
        source: PolicyError,
    },
}

/// One environment and its exploration noise.
pub struct Actor {
    pub env: TrainingEnv,
    pub noise: SplitMix64,
}

/// A rollout's transitions, in actor order, with their advantages and returns.
#[derive(Debug, Default)]
pub struct Rollout {
    pub transitions: Vec<Transition>,
    pub advantages: Vec<f64>,
    pub returns: Vec<f64>,
    pub summary: RolloutSummary,
}

/// What a rollout's episodes gave.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RolloutSummary {
    /// Episodes that ended inside the rollout, and their mean return.
    pub episodes: usize,
    pub mean_episode_reward: Option<f64>,
    /// Mean reward per step, and its two terms.
    pub mean_reward: f64,
    pub mean_exploration: f64,
    pub mean_odometry: f64,
    pub mean_abs_action: f64,
}

/// `steps` learner steps from every actor.
pub fn collect(
    actors: &mut [&mut Actor],
    ppo: &Ppo,
    steps: usize,
) -> Result<Rollout, RolloutError> {
    let parts: Vec<Result<ActorRollout, RolloutError>> = actors
        .par_iter_mut()
        .enumerate()
        .map(|(index, actor)| fly(index, actor, ppo, steps))
        .collect();
    let mut rollout = Rollout::default();
    let (mut episode_sum, mut sums) = (0.0, [0.0; 4]);
    for part in parts {
        let part = part?;
        rollout.summary.episodes += part.episode_rewards.len();
        episode_sum += part.episode_rewards.iter().sum::<f64>();
        for (s, v) in sums.iter_mut().zip(part.sums) {
            *s += v;
        }
        rollout.transitions.extend(part.transitions);
        rollout.advantages.extend(part.advantages);
        rollout.returns.extend(part.returns);
    }
    let n = rollout.transitions.len().max(1) as f64;
    let episodes = rollout.summary.episodes;
    rollout.summary = RolloutSummary {
        episodes,
        mean_episode_reward: (episodes > 0).then(|| episode_sum / episodes as f64),
        mean_reward: sums[0] / n,
        mean_exploration: sums[1] / n,
        mean_odometry: sums[2] / n,
        mean_abs_action: sums[3] / n,
    };
    Ok(rollout)
}

struct ActorRollout {
    transitions: Vec<Transition>,
    advantages: Vec<f64>,
    returns: Vec<f64>,
    episode_rewards: Vec<f64>,
    /// Sums of reward, its exploration and odometry terms, and |action|.
    sums: [f64; 4],
}

fn fly(
    index: usize,
    actor: &mut Actor,
    ppo: &Ppo,
    steps: usize,
) -> Result<ActorRollout, RolloutError> {
    let env_error = |source| RolloutError::Env {
        actor: index,
        source,
    };
    let policy_error = |source| RolloutError::Policy {
        actor: index,
        source,
    };
    let mut policy = ppo.policy.clone();
    let critic = &ppo.critic;
    let mut critic_cache = crate::mlp::Activations::default();
    let mut value_of = |features: &[f64]| critic.forward(features, &mut critic_cache)[0];
    let omega_max = policy.mpc().omega_max;
    let mut transitions = Vec::with_capacity(steps);
    let mut episode_rewards = Vec::new();
    let mut sums = [0.0; 4];
    let mut episode_reward = 0.0;
    let mut observation: Option<Observation> = Some(actor.env.reset().map_err(env_error)?);
    let mut advantages = Vec::with_capacity(steps);
    let mut returns = Vec::with_capacity(steps);
    let mut segment_start = 0;
    let mut noise = CorrelatedNoise::new(policy.noise_correlation());
    let innovation_sigma = policy.innovation_sigma();
    while transitions.len() < steps {
        let Some(observation_now) = observation.take() else {
            break;
        };
        let evaluation = policy
            .evaluate(&observation_now.features, &observation_now.context, 0.0)
            .map_err(policy_error)?;
        let noise_offset = noise.offset();
        let action = (evaluation.mean + noise.advance(innovation_sigma, actor.noise.normal()))
            .clamp(-omega_max, omega_max);
        let log_prob = policy.log_density(action - noise_offset, evaluation.mean);
        let value = value_of(&observation_now.features);
        let solution = policy.solver().solution().to_vec();
        let step = actor.env.step(action, &solution).map_err(env_error)?;
        episode_reward += step.reward.total;
        sums[0] += step.reward.total;
        sums[1] += step.reward.exploration;
        sums[2] += step.reward.odometry;
        sums[3] += action.abs();
        transitions.push(Transition {
            features: observation_now.features,
            context: observation_now.context,
            action,
            noise_offset,
            log_prob,
            value,
            reward: step.reward.total,
            done: step.done,
        });
        observation = match (step.done, step.observation) {
            (false, Some(next)) => Some(next),
            _ => {
                episode_rewards.push(episode_reward);
                episode_reward = 0.0;
                let (a, r) = gae(
                    &transitions[segment_start..],
                    0.0,
                    ppo.config.gamma,
                    ppo.config.lambda,
                );
                advantages.extend(a);
                returns.extend(r);
                segment_start = transitions.len();
                if transitions.len() >= steps {
                    None
                } else {
                    noise.reset();
                    Some(actor.env.reset().map_err(env_error)?)
                }
            }
        };
    }
    if let (true, Some(last)) = (segment_start < transitions.len(), &observation) {
        // Cut off mid-episode: bootstrap from the value of where it stopped.
        let bootstrap = value_of(&last.features);
        let (a, r) = gae(
            &transitions[segment_start..],
            bootstrap,
            ppo.config.gamma,
            ppo.config.lambda,
        );
        advantages.extend(a);
        returns.extend(r);
    }
    Ok(ActorRollout {
        transitions,
        advantages,
        returns,
        episode_rewards,
        sums,
    })
}
