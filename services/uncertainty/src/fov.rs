//! Which body-frame directions the LiDAR sees at a rotor angle.
//!
//! The rotor turns about the motor base's z axis, and the motor base has the body's
//! orientation, so `lidar_from_body(theta) = rotor_from_lidar^-1 * Rz(-theta)`. The mounting
//! offsets (8 cm from body to motor base, 4 to 6 cm from rotor to LiDAR) are ignored: the
//! panorama's ranges are metres, and a few centimetres of parallax move a pixel's direction
//! by well under a pixel beyond a metre or so. The figures are the [`SensorModel`]'s.

use aeos_types::{FieldOfView, SensorModel};
use glam::{DQuat, DVec3};

/// A LiDAR's field of view, its mounting on the rotor and its range limits, as the sampler
/// needs them: the view of a [`SensorModel`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFov {
    pub shape: FieldOfView,
    /// How the sensor sits on the rotor (rotation only; see the module docs).
    pub rotor_from_lidar: DQuat,
    /// Returns closer than this are not reported (blind zone), m.
    pub min_range: f64,
    /// Farthest return, m.
    pub max_range: f64,
}

impl SensorFov {
    /// What the sampler needs of `sensor`.
    pub fn of(sensor: &SensorModel) -> Self {
        Self {
            shape: sensor.field_of_view,
            rotor_from_lidar: sensor.mounting.rotor_from_lidar.rotation,
            min_range: sensor.min_range_m,
            max_range: sensor.max_range_m,
        }
    }

    /// [`SensorModel::mid360_tilted`]'s view.
    pub fn mid360_tilted() -> Self {
        Self::of(&SensorModel::mid360_tilted())
    }

    /// [`SensorModel::narrow70`]'s view.
    pub fn narrow70() -> Self {
        Self::of(&SensorModel::narrow70())
    }

    /// `lidar_from_body` rotation at rotor angle `theta`.
    pub fn lidar_from_body(&self, theta: f64) -> DQuat {
        self.rotor_from_lidar.inverse() * DQuat::from_rotation_z(-theta)
    }

    /// Whether a unit direction in the LiDAR frame lies in the field of view grown by
    /// `margin` (rad) on every side.
    pub fn contains_in_lidar(&self, direction_in_lidar: DVec3, margin: f64) -> bool {
        match self.shape {
            FieldOfView::ElevationBand {
                min_elevation_rad: min_elevation,
                max_elevation_rad: max_elevation,
            } => {
                let elevation = direction_in_lidar.z.clamp(-1.0, 1.0).asin();
                elevation >= min_elevation - margin && elevation <= max_elevation + margin
            }
            FieldOfView::Cone {
                half_angle_rad: half_angle,
            } => direction_in_lidar.x >= (half_angle + margin).min(std::f64::consts::PI).cos(),
        }
    }

    /// Whether the unit body-frame direction `direction_in_body` is seen at rotor angle
    /// `theta`, with the field of view grown by `margin` (rad).
    pub fn sees(&self, direction_in_body: DVec3, theta: f64, margin: f64) -> bool {
        self.contains_in_lidar(self.lidar_from_body(theta) * direction_in_body, margin)
    }

    /// Whether a return at `range` (m) would be reported.
    pub fn in_range(&self, range: f64) -> bool {
        range >= self.min_range && range <= self.max_range
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn narrow70_looks_along_the_rotor_angle() {
        let fov = SensorFov::narrow70();
        assert!(fov.sees(DVec3::X, 0.0, 0.0));
        assert!(!fov.sees(DVec3::Y, 0.0, 0.0));
        assert!(fov.sees(DVec3::Y, FRAC_PI_2, 0.0));
        assert!(!fov.sees(DVec3::X, FRAC_PI_2, 0.0));
        let off_axis = |deg: f64| DVec3::new(deg.to_radians().cos(), deg.to_radians().sin(), 0.0);
        assert!(fov.sees(off_axis(34.9), 0.0, 0.0));
        assert!(!fov.sees(off_axis(35.1), 0.0, 0.0));
        assert!(fov.sees(off_axis(35.1), 0.0, 0.5f64.to_radians()));
    }

    #[test]
    fn mid360_tilt_lifts_the_band_on_the_lidar_y_side() {
        let fov = SensorFov::mid360_tilted();
        // The LiDAR's z axis leans towards body -y (60 deg up), so the unseen cap above the
        // band sits over body -y and the unseen cap below it under body +y.
        let at = |az_deg: f64, el_deg: f64| {
            let (az, el) = (az_deg.to_radians(), el_deg.to_radians());
            DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
        };
        assert!(fov.sees(at(0.0, 0.0), 0.0, 0.0));
        assert!(fov.sees(at(90.0, 75.0), 0.0, 0.0));
        assert!(!fov.sees(at(-90.0, 75.0), 0.0, 0.0));
        assert!(fov.sees(at(-90.0, -35.0), 0.0, 0.0));
        assert!(!fov.sees(at(90.0, -35.0), 0.0, 0.0));
        // Turning the rotor half a turn swaps the sides.
        assert!(fov.sees(at(-90.0, 75.0), std::f64::consts::PI, 0.0));
        assert!(!fov.sees(DVec3::Z, 1.0, 0.0));
        assert!(!fov.sees(-DVec3::Z, 1.0, 0.0));
    }
}
