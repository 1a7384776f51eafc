//! The controller stage's core: one motor command per call, from the latest odometry,
//! uncertainty profile and panorama, with no allocation after construction.

use crate::compact::CompactCostMap;
use crate::config::{ControllerConfig, Inference};
use crate::cost_nn::LearnedCost;
use crate::cost_unc::{CostError, UncertaintyCost};
use crate::features::{InputError, NetworkInput};
use crate::mlp::NeuralCostMap;
use crate::mpc::{MpcProblem, MpcSolver, SolveReport};
use crate::policy::Policy;
use crate::rng::SplitMix64;
use crate::shipped::{CostMapWeights, LoadedWeights};
use crate::weights::WeightsError;
use aeos_types::{MotorCommand, Odometry, Panorama, Trace, UncertaintyProfile};

#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error("controller configuration: {0}")]
    Config(String),
    #[error(transparent)]
    Weights(#[from] WeightsError),
    #[error(transparent)]
    Profile(#[from] CostError),
    #[error("controller input: {0}")]
    Input(#[from] InputError),
}

/// The latest of each input at the time of the step.
#[derive(Debug, Clone, Copy)]
pub struct ControllerInputs<'a> {
    pub odometry: &'a Odometry,
    pub profile: Option<&'a UncertaintyProfile>,
    pub panorama: Option<&'a Panorama>,
    /// Current rotor angle (rad), from the encoder.
    pub rotor_angle: f64,
    pub time_ns: u64,
}

/// An input the configured policy needs but did not get.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissingInput {
    UncertaintyProfile,
    Panorama,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The configured policy.
    pub requested: Policy,
    /// The policy that produced the command (the fallback when an input is missing).
    pub applied: Policy,
    pub missing: Option<MissingInput>,
    /// The solve, for the MPC policies.
    pub solve: Option<SolveReport>,
    /// The network's cost coefficients, for the policies that use it.
    pub learned: Option<LearnedCost>,
}

pub struct Controller {
    config: ControllerConfig,
    solver: MpcSolver,
    /// The f32 reference; `None` when only the compact form was loaded (then inference is
    /// compact).
    network: Option<NeuralCostMap>,
    compact: CompactCostMap,
    /// Why the configured policy was replaced by the fallback at construction.
    weights_problem: Option<String>,
    uncertainty: UncertaintyCost,
    input: Box<NetworkInput>,
    rng: SplitMix64,
    last_command: Option<f64>,
    last_missing: Option<MissingInput>,
    first_step_ns: Option<u64>,
    seq: u64,
}

impl Controller {
    pub fn new(config: ControllerConfig, network: NeuralCostMap) -> Result<Self, ControllerError> {
        Self::with_weights(config, CostMapWeights::F32(network))
    }

    pub fn with_weights(
        config: ControllerConfig,
        weights: CostMapWeights,
    ) -> Result<Self, ControllerError> {
        if let Some(problem) = config.problem() {
            return Err(ControllerError::Config(problem));
        }
        let (network, compact) = match weights {
            CostMapWeights::F32(network) => {
                let compact = network.compact();
                (Some(network), compact)
            }
            CostMapWeights::Compact(compact) => {
                if config.inference == Inference::F32 {
                    return Err(ControllerError::Config(
                        "inference = \"f32\" needs the f32 reference weights, not the compact form"
                            .into(),
                    ));
                }
                (None, compact)
            }
        };
        let uncertainty = UncertaintyCost::new(config.mpc.kink_smoothing)?;
        tracing::info!(
            policy = %config.policy,
            kernel = ?compact.kernel(),
            compact_bytes = compact.size_bytes(),
            "controller ready"
        );
        Ok(Self {
            solver: MpcSolver::new(config.mpc),
            rng: SplitMix64::new(config.seed),
            config,
            network,
            compact,
            weights_problem: None,
            uncertainty,
            input: Box::default(),
            last_command: None,
            last_missing: None,
            first_step_ns: None,
            seq: 0,
        })
    }

    /// The weights the configuration asks for: `weights`, else the shipped ones, or a
    /// seeded network when `untrained` (warned about). Policies without the network load
    /// none. When the weights are missing or refused, aeos and nn-only are replaced by the
    /// fallback policy with a warning that names the problem ([`Self::weights_problem`]).
    pub fn from_config(mut config: ControllerConfig) -> Result<Self, ControllerError> {
        let seed = config.seed;
        if !config.policy.uses_network() {
            return Self::new(config, NeuralCostMap::seeded(seed));
        }
        match LoadedWeights::for_config(&config) {
            Ok(Some(loaded)) => Self::with_weights(config, loaded.weights),
            Ok(None) => {
                tracing::warn!(
                    seed = config.seed,
                    "untrained = true: policy {} runs an untrained network",
                    config.policy
                );
                Self::new(config, NeuralCostMap::seeded(seed))
            }
            Err(problem) => {
                let problem = problem.to_string();
                tracing::warn!(
                    "{problem}: policy {} flies the fallback policy {} instead",
                    config.policy,
                    config.fallback_policy
                );
                config.policy = config.fallback_policy;
                let mut controller = Self::new(config, NeuralCostMap::seeded(1))?;
                controller.weights_problem = Some(problem);
                Ok(controller)
            }
        }
    }

    /// Why the configured policy flies its fallback, if the weights were refused.
    pub fn weights_problem(&self) -> Option<&str> {
        self.weights_problem.as_deref()
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    pub fn solver(&self) -> &MpcSolver {
        &self.solver
    }

    /// The f32 reference, unless only the compact form was loaded.
    pub fn network(&self) -> Option<&NeuralCostMap> {
        self.network.as_ref()
    }

    pub fn compact(&self) -> &CompactCostMap {
        &self.compact
    }

    /// The last encoded network input.
    pub fn network_input(&self) -> &NetworkInput {
        &self.input
    }

    /// Computes a command into `out` (angular velocity, policy id, time, and a trace
    /// derived from the newest input; the caller stamps it). On error `out` is untouched,
    /// so the motor keeps the previous command; the error names the bad field.
    pub fn step(
        &mut self,
        inputs: &ControllerInputs,
        out: &mut MotorCommand,
    ) -> Result<StepReport, ControllerError> {
        let requested = self.config.policy;
        let missing = if requested.uses_uncertainty() && inputs.profile.is_none() {
            Some(MissingInput::UncertaintyProfile)
        } else if requested.uses_network() && inputs.panorama.is_none() {
            Some(MissingInput::Panorama)
        } else {
            None
        };
        if missing != self.last_missing {
            match missing {
                Some(input) => tracing::warn!(
                    ?input,
                    "controller: {requested} lacks an input, running {}",
                    self.config.fallback_policy
                ),
                None => tracing::info!("controller: inputs complete, running {requested}"),
            }
            self.last_missing = missing;
        }
        let first_step_ns = *self.first_step_ns.get_or_insert(inputs.time_ns);
        let warming_up = requested.uses_solver()
            && (inputs.time_ns.saturating_sub(first_step_ns) as f64) < self.config.warmup_s * 1e9;
        let applied = if missing.is_some() || warming_up {
            self.config.fallback_policy
        } else {
            requested
        };

        let mut solve = None;
        let mut learned = None;
        let omega = match applied {
            Policy::FixedSlow => self.config.slow_speed,
            Policy::FixedFast => self.config.fast_speed,
            Policy::Random => {
                let max = self.config.mpc.omega_max;
                self.rng.range(-max, max)
            }
            Policy::Mpc | Policy::NnOnly | Policy::Aeos => {
                if !inputs.rotor_angle.is_finite() {
                    return Err(InputError::NonFinite {
                        field: "rotor_angle",
                    }
                    .into());
                }
                let uncertainty = match (applied.uses_uncertainty(), inputs.profile) {
                    (true, Some(profile)) => {
                        self.uncertainty
                            .rebuild(profile, self.config.uncertainty_scale)?;
                        Some(&self.uncertainty)
                    }
                    _ => None,
                };
                if let (true, Some(panorama)) = (applied.uses_network(), inputs.panorama) {
                    self.input
                        .encode(&panorama.depth_lo, inputs.odometry, inputs.rotor_angle)?;
                    learned = Some(match (self.config.inference, &self.network) {
                        (Inference::F32, Some(network)) => network.infer(&self.input),
                        // Construction refuses f32 inference without the f32 network.
                        _ => self.compact.infer(&self.input),
                    });
                }
                let report = self.solver.solve(&MpcProblem {
                    theta: inputs.rotor_angle,
                    omega_prev: self.last_command,
                    uncertainty,
                    learned: learned.unwrap_or(LearnedCost::ZERO),
                });
                solve = Some(report);
                self.solver.solution()[0]
            }
        };
        if solve.is_none() {
            // The shifted old plan is stale once another policy has driven the rotor.
            self.solver.reset_warm_start();
        }

        let upstream = inputs
            .profile
            .map(|p| &p.trace)
            .or(inputs.panorama.map(|p| &p.trace))
            .unwrap_or(&inputs.odometry.trace);
        out.trace = Trace::derived(upstream, self.seq);
        out.time_ns = inputs.time_ns;
        out.angular_velocity = omega;
        out.policy = applied.id() as u32;
        out._reserved = 0;
        self.seq += 1;
        self.last_command = Some(omega);
        Ok(StepReport {
            requested,
            applied,
            missing,
            solve,
            learned,
        })
    }
}
