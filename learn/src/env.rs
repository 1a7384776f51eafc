//! The training environment: the closed loop in lockstep (sim -> ingest -> LIO -> panorama
//! -> uncertainty -> controller -> motor), with the learner's action as the motor command.
//! An episode is a window of `episode_s` drawn from the training part of the trajectory,
//! flown from the true state at its start. As the deployed controller does, the first
//! `warmup_s` of an episode fly the fallback speed; those steps are not the learner's.

use aeos_controller::{ControllerConfig, NetworkInput, UncertaintyCost, NETWORK_INPUTS};
use aeos_pipeline::{ClosedLoop, ClosedLoopError, Produced, Recorder, Start};
use aeos_types::{NoClock, Odometry, UncertaintyProfile};

use crate::policy::MpcContext;
use crate::reward::{RewardConfig, RewardState, RewardTerms};

#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Loop(#[from] ClosedLoopError),
    #[error("the closed loop has no active stages: training needs the panorama and C_unc")]
    NoActiveChain,
    #[error("episode window: {0}")]
    Window(String),
    #[error("observation: {0}")]
    Observation(String),
}

/// Where episodes may start, in sensor time, and how long they are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeWindows {
    pub first_start_ns: u64,
    pub last_start_ns: u64,
    pub episode_s: f64,
}

/// What the learner sees at a step, and what its MPC solve needs.
#[derive(Debug, Clone)]
pub struct Observation {
    pub features: Vec<f64>,
    pub context: MpcContext,
}

/// What one step gave.
#[derive(Debug, Clone)]
pub struct EnvStep {
    pub reward: RewardTerms,
    /// The episode is over (its window is flown, or the trajectory ended).
    pub done: bool,
    /// The next observation, `None` when done or when no scan completed.
    pub observation: Option<Observation>,
}

/// Catches what the reward and the observation need as the loop produces it.
#[derive(Default)]
struct Catch {
    reward: RewardState,
    voxel_m: f64,
    window_s: f64,
    odometry: Option<Odometry>,
    rotor_angle: f64,
    scan_done: bool,
    /// |estimate - truth| at the last period's end, m.
    position_error_m: Option<f64>,
}

impl Recorder for Catch {
    fn record(
        &mut self,
        produced: Produced<'_>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        match produced {
            Produced::Encoder(e) => self.rotor_angle = e.angle,
            Produced::Registered(scan) => self.reward.add_scan(scan, self.voxel_m),
            Produced::Odometry(o) => self.odometry = Some(*o),
            Produced::Profile(_) => self.scan_done = true,
            Produced::GroundTruth(t) => {
                if let Some(o) = &self.odometry {
                    self.reward.add_pose(o, t.position, self.window_s);
                    let squared: f64 = (0..3)
                        .map(|i| (o.position[i] - t.position[i]).powi(2))
                        .sum();
                    self.position_error_m = Some(squared.sqrt());
                }
            }
            _ => {}
        }
        Ok(())
    }
}

pub struct TrainingEnv {
    closed_loop: ClosedLoop,
    windows: EpisodeWindows,
    reward: RewardConfig,
    controller: ControllerConfig,
    catch: Catch,
    rng: aeos_controller::SplitMix64,
    input: Box<NetworkInput>,
    uncertainty: UncertaintyCost,
    episode_end_ns: u64,
    warmup_end_ns: u64,
    last_command: Option<f64>,
    /// The command the closed loop's own controller gave in the last period.
    own_command: Option<f64>,
    warm_start: Option<Vec<f64>>,
    steps: u64,
}

impl TrainingEnv {
    pub fn new(
        closed_loop: ClosedLoop,
        windows: EpisodeWindows,
        reward: RewardConfig,
        seed: u64,
    ) -> Result<Self, EnvError> {
        let controller = closed_loop
            .active()
            .ok_or(EnvError::NoActiveChain)?
            .controller_config()
            .clone();
        if !(windows.first_start_ns <= windows.last_start_ns && windows.episode_s > 0.0) {
            return Err(EnvError::Window(format!(
                "starts {}..{} ns with episodes of {} s",
                windows.first_start_ns, windows.last_start_ns, windows.episode_s
            )));
        }
        let uncertainty = UncertaintyCost::new(controller.mpc.kink_smoothing)
            .map_err(|e| EnvError::Observation(e.to_string()))?;
        Ok(Self {
            closed_loop,
            windows,
            catch: Catch {
                voxel_m: reward.voxel_m,
                window_s: reward.rte_window_s,
                ..Catch::default()
            },
            reward,
            controller,
            rng: aeos_controller::SplitMix64::new(seed),
            input: Box::default(),
            uncertainty,
            episode_end_ns: 0,
            warmup_end_ns: 0,
            last_command: None,
            own_command: None,
            warm_start: None,
            steps: 0,
        })
    }

    /// The generator that draws the episodes' windows.
    pub fn rng_state(&self) -> u64 {
        self.rng.state()
    }

    pub fn set_rng_state(&mut self, state: u64) {
        self.rng = aeos_controller::SplitMix64::new(state);
    }

    /// Environment steps taken by the learner's actions so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// A new episode: a window drawn from the training part, flown through the warm-up.
    /// Returns the first observation.
    pub fn reset(&mut self) -> Result<Observation, EnvError> {
        let span = self.windows.last_start_ns - self.windows.first_start_ns;
        let at_ns = self.windows.first_start_ns + (self.rng.uniform() * span as f64) as u64;
        self.closed_loop.reset(Start::FromTruth { at_ns })?;
        self.catch.reward.clear();
        self.catch.odometry = None;
        self.catch.position_error_m = None;
        let start = self.closed_loop.time_ns();
        self.episode_end_ns = start + (self.windows.episode_s * 1e9) as u64;
        self.warmup_end_ns = start + (self.controller.warmup_s * 1e9) as u64;
        self.last_command = None;
        self.own_command = None;
        self.warm_start = None;
        loop {
            let fallback = self.controller.fast_speed;
            let step = self.fly(Some(fallback))?;
            if step.done {
                return Err(EnvError::Window(format!(
                    "the episode from {at_ns} ns ended within its warm-up"
                )));
            }
            if self.closed_loop.time_ns() >= self.warmup_end_ns {
                if let Some(observation) = step.observation {
                    return Ok(observation);
                }
            }
        }
    }

    /// Applies `action` (rad/s) for one control period, or for as many as it takes the next
    /// scan to come through (their rewards summed). `solution` is the learner's MPC
    /// solution for the observation it acted on: the next solve warm-starts from it.
    pub fn step(&mut self, action: f64, solution: &[f64]) -> Result<EnvStep, EnvError> {
        self.steps += 1;
        self.warm_start = (!solution.is_empty()).then(|| solution.to_vec());
        let mut step = self.fly(Some(action))?;
        while !step.done && step.observation.is_none() {
            let more = self.fly(Some(action))?;
            step = EnvStep {
                reward: RewardTerms {
                    exploration: step.reward.exploration + more.reward.exploration,
                    odometry: step.reward.odometry + more.reward.odometry,
                    total: step.reward.total + more.reward.total,
                    rte_m: more.reward.rte_m.or(step.reward.rte_m),
                },
                ..more
            };
        }
        Ok(step)
    }

    /// One step as [`TrainingEnv::step`], the action the command of the closed loop's own
    /// controller (its configured policy) instead of a learner's: the reward of a
    /// reference policy over the same windows.
    pub fn step_with_own_policy(&mut self) -> Result<EnvStep, EnvError> {
        let action = self
            .own_command
            .or(self.last_command)
            .unwrap_or(self.controller.fast_speed);
        self.step(action, &[])
    }

    /// The speed applied in the last period, rad/s.
    pub fn last_command(&self) -> Option<f64> {
        self.last_command
    }

    /// |estimate - truth| of the position at the last period's end, m.
    pub fn position_error_m(&self) -> Option<f64> {
        self.catch.position_error_m
    }

    fn fly(&mut self, command: Option<f64>) -> Result<EnvStep, EnvError> {
        self.catch.scan_done = false;
        let out = self.closed_loop.step(command, &NoClock, &mut self.catch)?;
        if let Some(own) = out.as_ref().and_then(|o| o.command) {
            self.own_command = Some(own);
        }
        if command.is_some() {
            self.last_command = command;
        }
        let reward = self.catch.reward.take(&self.reward);
        let done = out.is_none() || self.closed_loop.time_ns() >= self.episode_end_ns;
        let observation = if done || !self.catch.scan_done {
            None
        } else {
            Some(self.observe()?)
        };
        Ok(EnvStep {
            reward,
            done,
            observation,
        })
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        let active = self.closed_loop.active().ok_or(EnvError::NoActiveChain)?;
        let odometry = self
            .catch
            .odometry
            .ok_or_else(|| EnvError::Observation("no odometry yet".into()))?;
        let rotor_angle = self.catch.rotor_angle;
        self.input
            .encode(&active.panorama().depth_lo, &odometry, rotor_angle)
            .map_err(|e| EnvError::Observation(e.to_string()))?;
        let profile: &UncertaintyProfile = active.profile();
        let uncertainty = match self
            .uncertainty
            .rebuild(profile, self.controller.uncertainty_scale)
        {
            Ok(()) => Some(self.uncertainty.clone()),
            Err(e) => {
                tracing::warn!("training observation without C_unc: {e}");
                None
            }
        };
        let mut features = Vec::with_capacity(NETWORK_INPUTS);
        features.extend(self.input.depth.iter().map(|&v| f64::from(v)));
        features.extend(self.input.state.iter().map(|&v| f64::from(v)));
        Ok(Observation {
            features,
            context: MpcContext {
                theta: rotor_angle,
                omega_prev: self.last_command,
                uncertainty,
                warm_start: self.warm_start.clone(),
            },
        })
    }
}
