//! Training of AEOS's learned cost map C_nn (the paper's section on the learned cost map,
//! `../shared/PAPER.md`): PPO with a Gaussian policy centred on the MPC's first command,
//! whose log-probability is differentiated through the MPC's solution by the implicit
//! function theorem and on through the network to every weight.
//!
//! - [`Mlp`]: a dense ReLU network in f64 with its backward pass, convertible to and from
//!   the controller's f32 [`NeuralCostMap`](aeos_controller::NeuralCostMap).
//! - [`GaussianMpcPolicy`]: the policy's mean (network -> C_nn -> MPC -> omega*_1), its
//!   log-probability and that log-probability's gradient.
//! - [`Adam`]: the optimiser, with global gradient-norm clipping.
//! - [`ppo`]: generalised advantage estimation and the clipped-objective update.
//! - [`env`]: the closed loop as an environment, with the [`reward`]; [`rollout`] runs
//!   several in parallel; [`heldout`] flies the policy's mean over a fixed window to
//!   judge it while it trains; [`exploration`] is the policy's noise, white or correlated
//!   in time.
//!
//! Everything here is plain f64 arithmetic over the controller crate: no training framework
//! enters the onboard binary.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

mod adam;
pub mod checkpoint;
pub mod env;
pub mod exploration;
pub mod heldout;
mod minibatch;
mod mlp;
mod policy;
pub mod ppo;
pub mod reward;
pub mod rollout;
pub mod trainer;

pub use adam::{clip_scale, global_norm, Adam, AdamConfig};
pub use mlp::{Activations, Mlp, MlpError};
pub use policy::{GaussianMpcPolicy, MpcContext, PolicyError, PolicyEvaluation};
