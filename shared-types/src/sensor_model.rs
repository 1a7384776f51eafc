//! The sensor model: the LiDAR's mounting on the rotor, its field of view, scan pattern,
//! range limits and noise. Defined once; the simulator, the LIO and the uncertainty sampler
//! all read this one value, and a flight log records the one it was flown with.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::RigidTransform;

/// Where the sensor sits: body <- motor base <- rotor(theta) <- LiDAR. The rotor turns
/// about the motor base's z axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mounting {
    pub body_from_motor_base: RigidTransform,
    pub rotor_from_lidar: RigidTransform,
}

impl Mounting {
    /// `body_from_lidar` at rotor angle `rotor_angle` (rad):
    /// `body_from_motor_base * Rz(rotor_angle) * rotor_from_lidar`.
    pub fn body_from_lidar(&self, rotor_angle: f64) -> RigidTransform {
        let rotor = RigidTransform::new(DQuat::from_rotation_z(rotor_angle), DVec3::ZERO);
        self.body_from_motor_base
            .compose(&rotor)
            .compose(&self.rotor_from_lidar)
    }
}

/// The shape of the field of view in the LiDAR frame (x forward, z up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum FieldOfView {
    /// All azimuths, elevations from `min_elevation_rad` to `max_elevation_rad` (Mid-360).
    ElevationBand {
        min_elevation_rad: f64,
        max_elevation_rad: f64,
    },
    /// A circular cone of `half_angle_rad` around the LiDAR's x axis (Avia-like).
    Cone { half_angle_rad: f64 },
}

/// The order in which the sensor's returns sweep its field of view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ScanPattern {
    /// Mid-360-like: a low-discrepancy sequence over the elevation band.
    Mid360,
    /// Avia-like rosette within a cone of `half_angle_rad`.
    Rosette { half_angle_rad: f64 },
}

/// A LiDAR on the rotor, with everything a stage needs to know of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorModel {
    /// The preset it came from ("mid360-tilted", "narrow70"), or a user's name.
    pub name: String,
    pub points_per_second: u32,
    /// Returns closer than this are not reported (blind zone), m.
    pub min_range_m: f64,
    /// Farthest return (10 % reflectivity), m.
    pub max_range_m: f64,
    /// Range noise, 1 sigma, m.
    pub range_sigma_m: f64,
    pub field_of_view: FieldOfView,
    pub scan_pattern: ScanPattern,
    pub mounting: Mounting,
}

/// The sensors that can be named.
pub const SENSOR_PRESETS: [&str; 2] = ["mid360-tilted", "narrow70"];

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorModelError {
    #[error("unknown sensor {0:?} (known: mid360-tilted, narrow70)")]
    UnknownPreset(String),
    #[error("sensor {name}: {field} = {value} {reason}")]
    Invalid {
        name: String,
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

/// The motor base 8 cm below the body origin, on both presets.
const BODY_FROM_MOTOR_BASE: RigidTransform =
    RigidTransform::new(DQuat::IDENTITY, DVec3::new(0.0, 0.0, -0.08));

impl SensorModel {
    /// Livox Mid-360: 200,000 points/s, 360 x (-7 .. +52) deg, blind zone 0.1 m, 40 m at
    /// 10 % reflectivity, about 2 cm range noise; tilted 30 deg about x, 6 cm up the rotor.
    pub fn mid360_tilted() -> Self {
        Self {
            name: "mid360-tilted".to_string(),
            points_per_second: 200_000,
            min_range_m: 0.1,
            max_range_m: 40.0,
            range_sigma_m: 0.02,
            field_of_view: FieldOfView::ElevationBand {
                min_elevation_rad: (-7f64).to_radians(),
                max_elevation_rad: 52f64.to_radians(),
            },
            scan_pattern: ScanPattern::Mid360,
            mounting: Mounting {
                body_from_motor_base: BODY_FROM_MOTOR_BASE,
                rotor_from_lidar: RigidTransform::new(
                    DQuat::from_rotation_x(30f64.to_radians()),
                    DVec3::new(0.0, 0.0, 0.06),
                ),
            },
        }
    }

    /// A narrow 70 deg sensor: 240,000 points/s like an Avia, 1 m blind zone, 40 m range,
    /// 2 cm noise, looking along the rotor's x axis, 5 cm out from it and 4 cm up.
    pub fn narrow70() -> Self {
        let half_angle_rad = 35f64.to_radians();
        Self {
            name: "narrow70".to_string(),
            points_per_second: 240_000,
            min_range_m: 1.0,
            max_range_m: 40.0,
            range_sigma_m: 0.02,
            field_of_view: FieldOfView::Cone { half_angle_rad },
            scan_pattern: ScanPattern::Rosette { half_angle_rad },
            mounting: Mounting {
                body_from_motor_base: BODY_FROM_MOTOR_BASE,
                rotor_from_lidar: RigidTransform::new(DQuat::IDENTITY, DVec3::new(0.05, 0.0, 0.04)),
            },
        }
    }

    /// The preset of this name (see [`SENSOR_PRESETS`]).
    pub fn preset(name: &str) -> Result<Self, SensorModelError> {
        match name {
            "mid360-tilted" => Ok(Self::mid360_tilted()),
            "narrow70" => Ok(Self::narrow70()),
            other => Err(SensorModelError::UnknownPreset(other.to_string())),
        }
    }

    /// Nanoseconds between two returns.
    pub fn point_period_ns(&self) -> f64 {
        1e9 / self.points_per_second as f64
    }

    /// Checks that the numbers describe a sensor (a model read from a file may not).
    pub fn validate(&self) -> Result<(), SensorModelError> {
        let invalid = |field, value: f64, reason| {
            Err(SensorModelError::Invalid {
                name: self.name.clone(),
                field,
                value,
                reason,
            })
        };
        if self.points_per_second == 0 {
            return invalid("points_per_second", 0.0, "must be positive");
        }
        if !(self.min_range_m.is_finite() && self.min_range_m >= 0.0) {
            return invalid("min_range_m", self.min_range_m, "must be finite and >= 0");
        }
        if !(self.max_range_m.is_finite() && self.max_range_m > self.min_range_m) {
            return invalid("max_range_m", self.max_range_m, "must exceed min_range_m");
        }
        if !(self.range_sigma_m.is_finite() && self.range_sigma_m >= 0.0) {
            return invalid(
                "range_sigma_m",
                self.range_sigma_m,
                "must be finite and >= 0",
            );
        }
        for (field, t) in [
            (
                "mounting.body_from_motor_base",
                self.mounting.body_from_motor_base,
            ),
            ("mounting.rotor_from_lidar", self.mounting.rotor_from_lidar),
        ] {
            if !t.is_finite() {
                return invalid(field, f64::NAN, "must be finite");
            }
            let norm = t.rotation.length();
            if (norm - 1.0).abs() > 1e-6 {
                return invalid(field, norm, "has a rotation quaternion whose norm is not 1");
            }
        }
        Ok(())
    }
}

/// The `[sensor]` section of the onboard configuration: a preset, and optionally the
/// mounting measured on the user's drone (its calibration) in place of the preset's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSettings {
    /// "mid360-tilted" (default) or "narrow70".
    pub preset: String,
    /// The calibrated mounting (default: the preset's).
    pub mounting: Option<Mounting>,
}

impl Default for SensorSettings {
    fn default() -> Self {
        Self {
            preset: "mid360-tilted".to_string(),
            mounting: None,
        }
    }
}

impl SensorSettings {
    pub fn to_model(&self) -> Result<SensorModel, SensorModelError> {
        let mut model = SensorModel::preset(&self.preset)?;
        if let Some(mounting) = self.mounting {
            model.mounting = mounting;
        }
        model.validate()?;
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_go_through_toml_bit_for_bit() {
        for name in SENSOR_PRESETS {
            let model = SensorModel::preset(name).expect("a preset");
            let text = toml::to_string(&model).expect("serialises");
            let back: SensorModel = toml::from_str(&text).expect("parses");
            assert_eq!(back, model, "{text}");
            assert!(back.validate().is_ok());
        }
    }

    #[test]
    fn unknown_presets_and_bad_numbers_are_named() {
        let unknown = SensorSettings {
            preset: "velodyne".into(),
            mounting: None,
        };
        assert!(unknown
            .to_model()
            .unwrap_err()
            .to_string()
            .contains("velodyne"));
        let mut bad = SensorModel::narrow70();
        bad.max_range_m = 0.5;
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("max_range_m"));
    }

    #[test]
    fn a_calibration_replaces_the_presets_mounting() {
        let mounting = Mounting {
            body_from_motor_base: RigidTransform::IDENTITY,
            rotor_from_lidar: RigidTransform::new(DQuat::IDENTITY, DVec3::new(0.1, 0.0, 0.0)),
        };
        let settings: SensorSettings = toml::from_str(
            "preset = \"narrow70\"\n[mounting.body_from_motor_base]\nrotation_xyzw = [0.0, 0.0, 0.0, 1.0]\ntranslation_m = [0.0, 0.0, 0.0]\n[mounting.rotor_from_lidar]\nrotation_xyzw = [0.0, 0.0, 0.0, 1.0]\ntranslation_m = [0.1, 0.0, 0.0]\n",
        )
        .expect("parses");
        let model = settings.to_model().expect("valid");
        assert_eq!(model.mounting, mounting);
        assert_eq!(model.points_per_second, 240_000);
    }
}
