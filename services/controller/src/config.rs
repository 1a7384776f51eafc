//! The controller's configuration (TOML `[controller]`); every field is optional and
//! defaults as documented.

use crate::cost_unc::UncertaintyScale;
use crate::mpc::MpcConfig;
use crate::policy::Policy;
use serde::Deserialize;
use std::path::PathBuf;

/// Which network implementation the controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Inference {
    /// int8 weights, u8 activations ([`crate::CompactCostMap`]).
    #[default]
    Compact,
    /// The f32 reference.
    F32,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Default "mpc": the policy that needs no trained weights (aeos and nn-only do).
    pub policy: Policy,
    /// Run while an input the policy needs has not arrived; one of fixed-slow, fixed-fast,
    /// random. Default "fixed-fast": full coverage of the scene until the uncertainty
    /// profile and the panorama flow.
    pub fallback_policy: Policy,
    /// Seconds from the first step during which the MPC policies (mpc, nn-only, aeos) run
    /// the fallback even when every input is there, so that the local map sees a full turn
    /// before they choose; the fixed-rate and random policies start at once.
    /// Default 1 s (a full turn at the fallback's 8 rad/s).
    pub warmup_s: f64,
    /// fixed-slow speed (rad/s), default 1.
    pub slow_speed: f64,
    /// fixed-fast speed (rad/s), default 8.
    pub fast_speed: f64,
    /// Seed of the random policy and of the untrained network, default 1.
    pub seed: u64,
    /// Cost-map weights file: the f32 reference (`.ncm`) or the compact int8 form
    /// (`.nc8`, for inference = "compact" only). Default none: the weights shipped in
    /// `models/` ([`crate::shipped_candidates`] says where they are looked for). When the
    /// file is missing or refused, aeos and nn-only fly `fallback_policy` with a warning.
    pub weights: Option<PathBuf>,
    /// Run a network seeded from `seed` instead of any weights, for experiments; default
    /// false.
    pub untrained: bool,
    /// Default "compact".
    pub inference: Inference,
    /// How the uncertainty profile is scaled; default "mean" (divided by its mean).
    pub uncertainty_scale: UncertaintyScale,
    pub mpc: MpcConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            policy: Policy::Mpc,
            fallback_policy: Policy::FixedFast,
            warmup_s: 1.0,
            slow_speed: 1.0,
            fast_speed: 8.0,
            seed: 1,
            weights: None,
            untrained: false,
            inference: Inference::Compact,
            uncertainty_scale: UncertaintyScale::Mean,
            mpc: MpcConfig::default(),
        }
    }
}

impl ControllerConfig {
    /// Why the configuration is unusable, if it is.
    pub fn problem(&self) -> Option<String> {
        if self.fallback_policy.uses_solver() {
            return Some(format!(
                "fallback_policy {} needs inputs itself; use fixed-slow, fixed-fast or random",
                self.fallback_policy
            ));
        }
        if !(self.warmup_s.is_finite() && self.warmup_s >= 0.0) {
            return Some(format!(
                "warmup_s {} must be a non-negative number of seconds",
                self.warmup_s
            ));
        }
        for (name, speed) in [
            ("slow_speed", self.slow_speed),
            ("fast_speed", self.fast_speed),
        ] {
            if !speed.is_finite() {
                return Some(format!("{name} {speed} is not finite"));
            }
        }
        self.mpc.problem()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_defaults_unknown_fields_and_policy_names() {
        let empty: ControllerConfig = toml::from_str("").unwrap();
        assert_eq!(empty, ControllerConfig::default());
        let set: ControllerConfig =
            toml::from_str("policy = \"mpc\"\ninference = \"f32\"\n[mpc]\nhorizon = 20\n").unwrap();
        assert_eq!(set.policy, Policy::Mpc);
        assert_eq!(set.inference, Inference::F32);
        assert_eq!(set.mpc.horizon, 20);
        assert_eq!(set.mpc.dt, 0.1);
        let err = toml::from_str::<ControllerConfig>("polcy = \"mpc\"").unwrap_err();
        assert!(err.to_string().contains("polcy"), "{err}");
        let err = toml::from_str::<ControllerConfig>("[mpc]\nhorizn = 3").unwrap_err();
        assert!(err.to_string().contains("horizn"), "{err}");
        let err = toml::from_str::<ControllerConfig>("policy = \"owl\"").unwrap_err();
        assert!(err.to_string().contains("nn-only"), "{err}");
        let bad = ControllerConfig {
            fallback_policy: Policy::Aeos,
            ..Default::default()
        };
        assert!(bad.problem().unwrap().contains("fallback_policy"));
    }
}
