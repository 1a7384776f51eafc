//! LiDAR models on a yaw rotor: where each return points, and how the sensor is mounted.

mod pattern;

use glam::{DQuat, DVec3};

use crate::Pose;

pub use pattern::{mid360_direction, rosette_direction};

/// The sensors the simulator knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SensorKind {
    /// Livox Mid-360: 360 x (-7..52) deg, non-repetitive, tilted 30 deg about x on the rotor.
    Mid360Tilted,
    /// A narrow field-of-view LiDAR (70 deg circular, Livox Avia-like rosette), looking out
    /// sideways from the rotor.
    Narrow70,
}

impl SensorKind {
    pub const ALL: [SensorKind; 2] = [SensorKind::Mid360Tilted, SensorKind::Narrow70];

    pub fn name(self) -> &'static str {
        match self {
            SensorKind::Mid360Tilted => "mid360-tilted",
            SensorKind::Narrow70 => "narrow70",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// A LiDAR and its mounting on the rotor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarModel {
    pub kind: SensorKind,
    pub points_per_second: u32,
    /// Returns closer than this are not reported (blind zone), m.
    pub min_range: f64,
    /// Farthest return (10 % reflectivity), m.
    pub max_range: f64,
    /// Range noise, 1 sigma, m.
    pub range_sigma: f64,
    /// `body_from_motor_base`: where the motor sits on the body.
    pub body_from_motor_base: Pose,
    /// `rotor_from_lidar`: how the sensor sits on the rotor.
    pub rotor_from_lidar: Pose,
}

impl LidarModel {
    /// Livox Mid-360 figures: 200,000 points/s, blind zone 0.1 m, 40 m at 10 % reflectivity,
    /// about 2 cm range noise; 30 deg tilt about x, 6 cm above the rotor axis' base.
    pub fn mid360_tilted() -> Self {
        Self {
            kind: SensorKind::Mid360Tilted,
            points_per_second: 200_000,
            min_range: 0.1,
            max_range: 40.0,
            range_sigma: 0.02,
            body_from_motor_base: Pose::new(DQuat::IDENTITY, DVec3::new(0.0, 0.0, -0.08)),
            rotor_from_lidar: Pose::new(
                DQuat::from_rotation_x(30f64.to_radians()),
                DVec3::new(0.0, 0.0, 0.06),
            ),
        }
    }

    /// A narrow 70 deg sensor: 240,000 points/s like an Avia, 1 m blind zone, 40 m range,
    /// 2 cm noise, looking along the rotor's x axis, 5 cm out from it.
    pub fn narrow70() -> Self {
        Self {
            kind: SensorKind::Narrow70,
            points_per_second: 240_000,
            min_range: 1.0,
            max_range: 40.0,
            range_sigma: 0.02,
            body_from_motor_base: Pose::new(DQuat::IDENTITY, DVec3::new(0.0, 0.0, -0.08)),
            rotor_from_lidar: Pose::new(DQuat::IDENTITY, DVec3::new(0.05, 0.0, 0.04)),
        }
    }

    pub fn of(kind: SensorKind) -> Self {
        match kind {
            SensorKind::Mid360Tilted => Self::mid360_tilted(),
            SensorKind::Narrow70 => Self::narrow70(),
        }
    }

    /// The unit direction, in the LiDAR frame, of return number `index` since the sensor
    /// started (the patterns never repeat).
    pub fn direction(&self, index: u64) -> DVec3 {
        match self.kind {
            SensorKind::Mid360Tilted => mid360_direction(index),
            SensorKind::Narrow70 => {
                rosette_direction(index, self.points_per_second, 35f64.to_radians())
            }
        }
    }

    /// `body_from_lidar` at rotor angle `theta`: body <- motor base <- rotor(theta) <- LiDAR.
    pub fn body_from_lidar(&self, theta: f64) -> Pose {
        let rotor = Pose::new(DQuat::from_rotation_z(theta), DVec3::ZERO);
        self.body_from_motor_base
            .compose(&rotor)
            .compose(&self.rotor_from_lidar)
    }

    /// Nanoseconds between two returns.
    pub fn point_period_ns(&self) -> f64 {
        1e9 / self.points_per_second as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mid360_covers_its_field_of_view_and_nothing_else() {
        let model = LidarModel::mid360_tilted();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut quadrants = [0u32; 4];
        for i in 0..20_000 {
            let d = model.direction(i);
            assert!((d.length() - 1.0).abs() < 1e-12);
            let elevation = d.z.asin().to_degrees();
            lo = lo.min(elevation);
            hi = hi.max(elevation);
            let q =
                ((d.y.atan2(d.x) + std::f64::consts::PI) / std::f64::consts::FRAC_PI_2) as usize;
            quadrants[q.min(3)] += 1;
        }
        assert!(lo >= -7.0 - 1e-9 && lo < -6.5, "{lo}");
        assert!(hi <= 52.0 + 1e-9 && hi > 51.5, "{hi}");
        for q in quadrants {
            assert!((4_700..5_300).contains(&q), "{quadrants:?}");
        }
    }

    #[test]
    fn narrow70_stays_within_35_degrees_of_its_axis() {
        let model = LidarModel::narrow70();
        let mut max_off_axis: f64 = 0.0;
        for i in 0..24_000 {
            let d = model.direction(i);
            max_off_axis = max_off_axis.max(d.x.clamp(-1.0, 1.0).acos().to_degrees());
        }
        assert!(
            max_off_axis <= 35.0 + 1e-9 && max_off_axis > 34.0,
            "{max_off_axis}"
        );
    }

    #[test]
    fn the_rotor_turns_the_sensor_about_body_z() {
        let model = LidarModel::mid360_tilted();
        let forward = DVec3::X;
        let at_0 = model.body_from_lidar(0.0).transform_vector(forward);
        let at_90 = model
            .body_from_lidar(std::f64::consts::FRAC_PI_2)
            .transform_vector(forward);
        assert!((at_0 - DVec3::X).length() < 1e-12);
        assert!((at_90 - DVec3::Y).length() < 1e-12);
        // The 30 deg tilt about x lifts the sensor's y axis out of the horizontal plane.
        let side = model.body_from_lidar(0.0).transform_vector(DVec3::Y);
        assert!((side.z - 0.5).abs() < 1e-12, "{side:?}");
    }
}
