//! Settings of the uncertainty sampler (TOML, every field optional).

use std::f64::consts::TAU;

use aeos_types::UNCERTAINTY_MAX_SAMPLES;
use serde::Deserialize;

use crate::error::UncertaintyError;

/// `U(theta_s) = tr((Lambda / residual_sigma^2 + regularisation I + Sigma_prior^-1)^-1)` at
/// `theta_s = theta_0 + s delta_theta`, `s < samples`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UncertaintyConfig {
    /// Spacing of the candidate rotor angles, rad (default 5 deg = 0.0873 rad, five
    /// panorama columns).
    pub delta_theta: f64,
    /// Candidate angles, 1 to 360, spanning at most one turn (default 72: a full turn).
    pub samples: u32,
    /// One-sigma point-to-plane residual, m: `Lambda` is weighted by `1 / residual_sigma^2`
    /// so that it adds to the odometry's prior information in the same units (default
    /// 0.03, the LIO update's point sigma). Without a prior it only scales U.
    pub residual_sigma: f64,
    /// Information added to every pose direction, 1/rad^2 and 1/m^2: a prior of 1 rad and
    /// 1 m standard deviation at the default 1.0. It keeps directions that no plane
    /// constrains finite: such a direction adds `1 / regularisation` to U, and an angle
    /// that sees nothing (with no prior) has U = 6 / regularisation. One pixel of a wall
    /// at 3 m gives ~1100 (default sigma), so real constraints are never masked.
    pub regularisation: f64,
    /// Seconds the views taken are remembered ([`crate::ViewMemory`]): their information is
    /// added to every angle's, so that U rates an angle by what it adds to the last views.
    /// 0 turns it off. Default 0.3 s (three frames).
    pub view_memory_s: f64,
    /// Information an empty pixel not looked at within `unexplored_after_s` is given, as
    /// a fraction of a surface facing the sensor along the pixel ([`crate::ViewCoverage`]):
    /// U then rates a direction whose points the local map has forgotten, or never had, as
    /// what it probably holds, not as nothing. 0 turns it off (the default). With a
    /// narrow field of view, which holds still on the one stretch of wall it knows, 1.0
    /// makes it look around (README, closed loop).
    pub unexplored_weight: f64,
    /// Seconds after which a pixel looked at counts as unexplored again (default 10, the
    /// panorama's local map window: by then its points have left the map).
    pub unexplored_after_s: f64,
    /// Half-width k in pixels of the window the panorama's normals are averaged over
    /// before use, `(2k + 1)^2` pixels ([`crate::smoothing`]); 0 uses them as they are.
    /// Default 2 (5 x 5 pixels, 5 deg).
    pub normal_smoothing_px: u32,
}

impl Default for UncertaintyConfig {
    fn default() -> Self {
        Self {
            delta_theta: 5f64.to_radians(),
            samples: 72,
            residual_sigma: 0.03,
            regularisation: 1.0,
            view_memory_s: 0.3,
            unexplored_weight: 0.0,
            unexplored_after_s: 10.0,
            normal_smoothing_px: 2,
        }
    }
}

impl UncertaintyConfig {
    pub fn validate(&self) -> Result<(), UncertaintyError> {
        if !(self.delta_theta.is_finite() && self.delta_theta > 0.0 && self.delta_theta <= TAU) {
            return Err(UncertaintyError::InvalidDeltaTheta(self.delta_theta));
        }
        if self.samples == 0 || self.samples as usize > UNCERTAINTY_MAX_SAMPLES {
            return Err(UncertaintyError::InvalidSampleCount {
                requested: self.samples,
                max: UNCERTAINTY_MAX_SAMPLES,
            });
        }
        // The last sample sits (samples - 1) steps on; one step more closes the turn.
        if self.samples as f64 * self.delta_theta > TAU * (1.0 + 1e-9) {
            return Err(UncertaintyError::MoreThanOneTurn {
                samples: self.samples,
                delta_theta: self.delta_theta,
            });
        }
        if !(self.residual_sigma.is_finite() && self.residual_sigma > 0.0) {
            return Err(UncertaintyError::InvalidResidualSigma(self.residual_sigma));
        }
        if !(self.regularisation.is_finite() && self.regularisation > 0.0) {
            return Err(UncertaintyError::InvalidRegularisation(self.regularisation));
        }
        if !(self.view_memory_s.is_finite() && self.view_memory_s >= 0.0) {
            return Err(UncertaintyError::InvalidViewMemory(self.view_memory_s));
        }
        if self.normal_smoothing_px > 16 {
            return Err(UncertaintyError::InvalidNormalSmoothing(
                self.normal_smoothing_px,
            ));
        }
        if !(self.unexplored_weight.is_finite() && self.unexplored_weight >= 0.0) {
            return Err(UncertaintyError::InvalidUnexplored {
                field: "unexplored_weight",
                value: self.unexplored_weight,
            });
        }
        if !(self.unexplored_after_s.is_finite() && self.unexplored_after_s > 0.0) {
            return Err(UncertaintyError::InvalidUnexplored {
                field: "unexplored_after_s",
                value: self.unexplored_after_s,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_toml_overrides_fields() {
        assert_eq!(UncertaintyConfig::default().validate(), Ok(()));
        let config: UncertaintyConfig =
            toml::from_str("samples = 36\ndelta_theta = 0.17453292519943295").unwrap();
        assert_eq!(config.samples, 36);
        assert_eq!(config.regularisation, 1.0);
        assert_eq!(config.validate(), Ok(()));
        assert!(toml::from_str::<UncertaintyConfig>("sample = 36").is_err());
    }

    #[test]
    fn bad_settings_are_named() {
        let with = |f: fn(&mut UncertaintyConfig)| {
            let mut config = UncertaintyConfig::default();
            f(&mut config);
            config.validate()
        };
        assert_eq!(
            with(|c| c.delta_theta = f64::NAN)
                .map_err(|e| matches!(e, UncertaintyError::InvalidDeltaTheta(_))),
            Err(true)
        );
        assert_eq!(
            with(|c| c.delta_theta = -0.1),
            Err(UncertaintyError::InvalidDeltaTheta(-0.1))
        );
        assert_eq!(
            with(|c| c.samples = 361),
            Err(UncertaintyError::InvalidSampleCount {
                requested: 361,
                max: 360
            })
        );
        assert_eq!(
            with(|c| c.samples = 0),
            Err(UncertaintyError::InvalidSampleCount {
                requested: 0,
                max: 360
            })
        );
        assert!(matches!(
            with(|c| c.samples = 73),
            Err(UncertaintyError::MoreThanOneTurn { samples: 73, .. })
        ));
        assert_eq!(
            with(|c| c.regularisation = 0.0),
            Err(UncertaintyError::InvalidRegularisation(0.0))
        );
        assert_eq!(
            with(|c| c.residual_sigma = f64::INFINITY),
            Err(UncertaintyError::InvalidResidualSigma(f64::INFINITY))
        );
        let one_degree = UncertaintyConfig {
            delta_theta: 1f64.to_radians(),
            samples: 360,
            ..UncertaintyConfig::default()
        };
        assert_eq!(one_degree.validate(), Ok(()));
    }
}
