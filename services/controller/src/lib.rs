//! The controller stage of AEOS: the hybrid MPC over the analytical uncertainty cost C_unc
//! and the learned cost map C_nn, the paper's baseline policies, and the motor command.
//!
//! - [`UncertaintyCost`]: C_unc, periodic piecewise-linear in the rotor angle.
//! - [`NeuralCostMap`] (f32 reference) and [`CompactCostMap`] (int8, L2-resident): the
//!   network from panorama and state to C_nn's coefficients ([`LearnedCost`]); weights
//!   files in [`weights`].
//! - [`MpcSolver`]: projected Newton over the horizon's speeds; [`implicit_gradient`]:
//!   d omega* / d phi for training.
//! - [`Controller`]: one [`MotorCommand`](aeos_types::MotorCommand) per step for a
//!   configured [`Policy`].

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

mod cholesky;
mod compact;
pub mod compact_file;
mod config;
mod controller;
mod cost_nn;
mod cost_unc;
mod features;
mod implicit;
mod int8_dot;
mod knot_index;
mod mlp;
mod mpc;
mod objective;
mod policy;
mod rng;
mod shipped;
mod stage;
pub mod weights;

pub use compact::CompactCostMap;
pub use config::{ControllerConfig, Inference};
pub use controller::{Controller, ControllerError, ControllerInputs, MissingInput, StepReport};
pub use cost_nn::{LearnedCost, OutputMapping};
pub use cost_unc::{CostError, CostPiece, UncertaintyCost, UncertaintyScale};
pub use features::{
    InputError, NetworkInput, DEPTH_INPUTS, DEPTH_RANGE_M, FEATURE_LAYOUT_VERSION, NETWORK_INPUTS,
    STATE_INPUTS, VELOCITY_SCALE_M_S,
};
pub use implicit::{implicit_gradient, ImplicitError, ImplicitGradient};
pub use int8_dot::{DotKernel, ROW_BLOCK as DOT_ROW_BLOCK};
pub use mlp::{DenseLayer, NeuralCostMap, HIDDEN, LAYER_SHAPES, OUTPUTS};
pub use mpc::{MpcConfig, MpcProblem, MpcSolver, SolveReport, MAX_HORIZON};
pub use objective::Objective;
pub use policy::{Policy, UnknownPolicy};
pub use rng::SplitMix64;
pub use shipped::{
    shipped_candidates, shipped_path, CostMapWeights, LoadedWeights, SHIPPED_COMPACT, SHIPPED_F32,
};
pub use stage::{ControllerStage, ControllerStageError};
pub use weights::{WeightsError, WeightsProblem};

#[cfg(test)]
mod tests;
