//! The learner judged while it trains: its mean command (no exploration noise) flown over a
//! fixed window, and the APE of that flight. The window starts from the true state, so the
//! estimate and the truth share their frame, and the APE is the RMS position error aligned
//! at the first pose.

use crate::env::{EnvError, TrainingEnv};
use crate::policy::{GaussianMpcPolicy, PolicyError};

#[derive(Debug, thiserror::Error)]
pub enum HeldOutError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error("the window gave no estimate to compare with the truth")]
    NoEstimate,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldOutFlight {
    /// Control periods flown by the policy (after the warm-up).
    pub steps: u64,
    /// RMS of |estimate - truth| over those periods, m.
    pub ape_m: f64,
    /// |estimate - truth| at the window's end, m.
    pub end_error_m: f64,
    pub mean_abs_action: f64,
}

/// Flies `env`'s next window with `policy`'s mean command. `policy` is a copy: its solver's
/// warm starts change, the weights do not.
pub fn fly_mean(
    policy: &mut GaussianMpcPolicy,
    env: &mut TrainingEnv,
) -> Result<HeldOutFlight, HeldOutError> {
    let mut observation = Some(env.reset()?);
    let (mut steps, mut squared, mut errors, mut actions) = (0u64, 0.0, 0u64, 0.0);
    while let Some(now) = observation.take() {
        let mean = policy.evaluate(&now.features, &now.context, 0.0)?.mean;
        let solution = policy.solver().solution().to_vec();
        let step = env.step(mean, &solution)?;
        steps += 1;
        actions += mean.abs();
        if let Some(e) = env.position_error_m() {
            squared += e * e;
            errors += 1;
        }
        if !step.done {
            observation = step.observation;
        }
    }
    let end_error_m = env.position_error_m().ok_or(HeldOutError::NoEstimate)?;
    if errors == 0 {
        return Err(HeldOutError::NoEstimate);
    }
    Ok(HeldOutFlight {
        steps,
        ape_m: (squared / errors as f64).sqrt(),
        end_error_m,
        mean_abs_action: actions / steps.max(1) as f64,
    })
}
