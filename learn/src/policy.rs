//! The stochastic policy PPO trains (`../shared/PAPER.md`, "PPO and the IFT"):
//! a ~ N(mu, sigma^2) with mu = omega*_1(phi), the first speed of the MPC solved over
//! C_unc + C_nn(phi) + rho omega^2, phi the mapped outputs of the network, and log sigma a
//! free parameter. The gradient of log pi(a) is
//! (a - mu) / sigma^2 * d omega*_1 / d phi * d phi / d z * d z / d weights,
//! the second factor by the implicit function theorem ([`implicit_gradient`]), the third
//! the output mapping's derivative, the last the network's backward pass.
//!
//! With exploration correlated in time ([`crate::exploration`]) the density is that of the
//! innovation: callers pass the action less the noise's offset phi e_{t-1}, and the sd is
//! sqrt(1 - phi^2) sigma.

use aeos_controller::{
    implicit_gradient, ImplicitError, LearnedCost, MpcConfig, MpcProblem, MpcSolver, OutputMapping,
    UncertaintyCost,
};

use crate::exploration::innovation_scale;
use crate::mlp::{Activations, Mlp};

/// ln(2 pi) / 2.
const HALF_LN_TAU: f64 = 0.918_938_533_204_672_8;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolicyError {
    #[error("the network gave a non-finite output {output} (raw outputs {raw:?})")]
    NonFiniteOutput { output: usize, raw: [f64; 4] },
    #[error("the MPC solution has no implicit gradient: {0}")]
    Implicit(#[from] ImplicitError),
    #[error("accumulate_gradient was called before evaluate")]
    NotEvaluated,
    #[error("the network has {outputs} outputs; the cost map needs 4")]
    WrongOutputs { outputs: usize },
    #[error("exploration noise correlation {0} must be in [0, 1)")]
    BadNoiseCorrelation(f64),
}

/// What one step's MPC solve needs besides the network: the state, C_unc (`None`: the
/// nn-only policy) and the solution the solver warm-started from, so that a stored sample
/// replays its step's solve exactly.
#[derive(Debug, Clone)]
pub struct MpcContext {
    pub theta: f64,
    pub omega_prev: Option<f64>,
    pub uncertainty: Option<UncertaintyCost>,
    pub warm_start: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicyEvaluation {
    /// omega*_1, the Gaussian's mean.
    pub mean: f64,
    /// log pi(action) at the evaluated action.
    pub log_prob: f64,
    pub cost: LearnedCost,
    pub raw: [f64; 4],
}

#[derive(Debug, Clone)]
pub struct GaussianMpcPolicy {
    pub network: Mlp,
    pub mapping: OutputMapping,
    pub log_sigma: f64,
    /// phi of the exploration noise (0: white).
    noise_correlation: f64,
    solver: MpcSolver,
    cache: Activations,
    last: Option<PolicyEvaluation>,
}

impl GaussianMpcPolicy {
    pub fn new(
        network: Mlp,
        mapping: OutputMapping,
        log_sigma: f64,
        mpc: MpcConfig,
    ) -> Result<Self, PolicyError> {
        if network.outputs() != 4 {
            return Err(PolicyError::WrongOutputs {
                outputs: network.outputs(),
            });
        }
        Ok(Self {
            network,
            mapping,
            log_sigma,
            noise_correlation: 0.0,
            solver: MpcSolver::new(mpc),
            cache: Activations::default(),
            last: None,
        })
    }

    /// Explores with noise of correlation `phi` in [0, 1) from one step to the next
    /// ([`crate::exploration`]).
    pub fn with_noise_correlation(mut self, phi: f64) -> Result<Self, PolicyError> {
        if !(0.0..1.0).contains(&phi) {
            return Err(PolicyError::BadNoiseCorrelation(phi));
        }
        self.noise_correlation = phi;
        Ok(self)
    }

    pub fn noise_correlation(&self) -> f64 {
        self.noise_correlation
    }

    /// The exploration noise's stationary sd.
    pub fn sigma(&self) -> f64 {
        self.log_sigma.exp()
    }

    /// The sd of one step's innovation, sqrt(1 - phi^2) sigma (sigma for white noise).
    pub fn innovation_sigma(&self) -> f64 {
        innovation_scale(self.noise_correlation) * self.sigma()
    }

    /// For white noise the scale is exactly 1 and its logarithm exactly 0, so these are
    /// sigma's own bits.
    fn log_innovation_sigma(&self) -> f64 {
        self.log_sigma + innovation_scale(self.noise_correlation).ln()
    }

    pub fn mpc(&self) -> &MpcConfig {
        self.solver.config()
    }

    /// The solver after the last [`GaussianMpcPolicy::evaluate`]: its solution is the one
    /// the next step of an episode warm-starts from.
    pub fn solver(&self) -> &MpcSolver {
        &self.solver
    }

    /// log N(action; mean, s^2), s the innovation's sd; `action` less the noise's offset.
    pub fn log_density(&self, action: f64, mean: f64) -> f64 {
        let z = (action - mean) / self.innovation_sigma();
        -0.5 * z * z - self.log_innovation_sigma() - HALF_LN_TAU
    }

    /// One step's entropy given the past, 1/2 + ln(2 pi)/2 + log s.
    pub fn entropy(&self) -> f64 {
        0.5 + HALF_LN_TAU + self.log_innovation_sigma()
    }

    /// The mean at `features` and `context`, and log pi(`action`).
    pub fn evaluate(
        &mut self,
        features: &[f64],
        context: &MpcContext,
        action: f64,
    ) -> Result<PolicyEvaluation, PolicyError> {
        self.last = None;
        let out = self.network.forward(features, &mut self.cache);
        let raw = [out[0], out[1], out[2], out[3]];
        if let Some(output) = raw.iter().position(|z| !z.is_finite()) {
            return Err(PolicyError::NonFiniteOutput { output, raw });
        }
        let cost = self.mapping.apply_f64(raw);
        self.solver.set_warm_start(context.warm_start.as_deref());
        self.solver.solve(&problem(context, cost));
        let mean = self.solver.solution()[0];
        let evaluation = PolicyEvaluation {
            mean,
            log_prob: self.log_density(action, mean),
            cost,
            raw,
        };
        self.last = Some(evaluation);
        Ok(evaluation)
    }

    /// Adds `scale` times d log pi(`action`) / d weights into `gradient` (the network's
    /// parameter layout) at the last [`GaussianMpcPolicy::evaluate`], which must have been
    /// of the same `context` and `action`; returns `scale` times d log pi / d log sigma.
    pub fn accumulate_gradient(
        &mut self,
        context: &MpcContext,
        action: f64,
        scale: f64,
        gradient: &mut [f64],
    ) -> Result<f64, PolicyError> {
        let last = self.last.ok_or(PolicyError::NotEvaluated)?;
        let sigma2 = self.innovation_sigma() * self.innovation_sigma();
        let residual = action - last.mean;
        let jacobian = implicit_gradient(&self.solver, &problem(context, last.cost))?;
        let d_mean = jacobian.first_command();
        let d_phi = self.mapping.derivative_f64(last.raw);
        let along = scale * residual / sigma2;
        let output_gradient: [f64; 4] = std::array::from_fn(|p| along * d_mean[p] * d_phi[p]);
        if along != 0.0 {
            self.network
                .backward(&self.cache, &output_gradient, gradient);
        }
        Ok(scale * (residual * residual / sigma2 - 1.0))
    }
}

fn problem(context: &MpcContext, learned: LearnedCost) -> MpcProblem<'_> {
    MpcProblem {
        theta: context.theta,
        omega_prev: context.omega_prev,
        uncertainty: context.uncertainty.as_ref(),
        learned,
    }
}
