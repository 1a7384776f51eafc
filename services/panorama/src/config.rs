//! Configuration of the panorama stage.

use serde::{Deserialize, Serialize};

use crate::PanoramaError;

/// Largest accepted `max_points`: the local map and the builder preallocate about 36 bytes
/// per point, so this bounds them to about 600 MB.
pub const MAX_POINTS_MAX: usize = 16_000_000;

/// Settings of the local map and the panorama build.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct PanoramaConfig {
    /// Scans older than this (seconds) before the newest scan, or before the build time,
    /// leave the local map. Default 10 s: long enough that the angles the rotor is not
    /// looking at still have geometry (the uncertainty stage rates angles by it).
    pub time_window_s: f64,
    /// Points the local map holds at most; when a new scan does not fit, the oldest scans
    /// are dropped first. Default 150_000 (10 s of 20,000-point scans at `point_stride` 16).
    pub max_points: usize,
    /// Scans the local map holds at most (oldest dropped first). Default 128.
    pub max_scans: usize,
    /// Every this many finite points of a registered scan are kept (1 keeps all), so that
    /// the window can span seconds within `max_points`. Default 16: 1,250 points a scan,
    /// 125,000 in 10 s, as many as one second of whole scans, so the build costs the same.
    pub point_stride: usize,
    /// Points closer to the body than this (metres) are not projected: they are the airframe
    /// or no-return points, and a range of 0 means "nothing seen". Default 0.1 m.
    pub min_range_m: f32,
    /// A neighbouring pixel whose range differs from the centre's by more than this fraction
    /// of the centre's range is across a depth discontinuity and is not used for the
    /// normal. Default 0.1.
    pub normal_max_relative_jump: f32,
}

impl Default for PanoramaConfig {
    fn default() -> Self {
        Self {
            time_window_s: 10.0,
            max_points: 150_000,
            max_scans: 128,
            point_stride: 16,
            min_range_m: 0.1,
            normal_max_relative_jump: 0.1,
        }
    }
}

impl PanoramaConfig {
    /// Checks every field against its valid range.
    pub fn validate(&self) -> Result<(), PanoramaError> {
        let invalid = |field: &'static str, reason: String| {
            Err(PanoramaError::InvalidConfig { field, reason })
        };
        if !(self.time_window_s.is_finite() && self.time_window_s > 0.0) {
            return invalid(
                "time_window_s",
                format!(
                    "must be a positive number of seconds, got {}",
                    self.time_window_s
                ),
            );
        }
        if self.max_points == 0 || self.max_points > MAX_POINTS_MAX {
            return invalid(
                "max_points",
                format!("must be in 1..={MAX_POINTS_MAX}, got {}", self.max_points),
            );
        }
        if self.max_scans == 0 {
            return invalid("max_scans", "must be at least 1, got 0".to_string());
        }
        if self.point_stride == 0 || self.point_stride > 1024 {
            return invalid(
                "point_stride",
                format!("must be in 1..=1024, got {}", self.point_stride),
            );
        }
        if !(self.min_range_m.is_finite() && self.min_range_m >= 0.0) {
            return invalid(
                "min_range_m",
                format!("must be a non-negative distance, got {}", self.min_range_m),
            );
        }
        if !(self.normal_max_relative_jump.is_finite() && self.normal_max_relative_jump > 0.0) {
            return invalid(
                "normal_max_relative_jump",
                format!(
                    "must be a positive fraction, got {}",
                    self.normal_max_relative_jump
                ),
            );
        }
        Ok(())
    }

    /// `time_window_s` in nanoseconds.
    pub fn time_window_ns(&self) -> u64 {
        (self.time_window_s * 1e9).round() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_documented_values() {
        let config = PanoramaConfig::default();
        assert_eq!(config.validate(), Ok(()));
        assert_eq!(config.time_window_ns(), 10_000_000_000);
        assert_eq!(config.max_points, 150_000);
    }

    #[test]
    fn toml_fills_missing_fields_with_defaults_and_rejects_unknown_ones() {
        let config: PanoramaConfig = toml::from_str("max_points = 5000").expect("valid toml");
        assert_eq!(config.max_points, 5000);
        assert_eq!(config.time_window_s, 10.0);
        assert!(toml::from_str::<PanoramaConfig>("max_point = 5000").is_err());
    }

    #[test]
    fn out_of_range_fields_are_named() {
        let bad = [
            PanoramaConfig {
                time_window_s: f64::NAN,
                ..Default::default()
            },
            PanoramaConfig {
                max_points: 0,
                ..Default::default()
            },
            PanoramaConfig {
                max_scans: 0,
                ..Default::default()
            },
            PanoramaConfig {
                min_range_m: -1.0,
                ..Default::default()
            },
            PanoramaConfig {
                normal_max_relative_jump: 0.0,
                ..Default::default()
            },
        ];
        let fields = [
            "time_window_s",
            "max_points",
            "max_scans",
            "min_range_m",
            "normal_max_relative_jump",
        ];
        for (config, expected) in bad.iter().zip(fields) {
            match config.validate() {
                Err(PanoramaError::InvalidConfig { field, .. }) => assert_eq!(field, expected),
                other => panic!("{expected}: expected InvalidConfig, got {other:?}"),
            }
        }
    }
}
