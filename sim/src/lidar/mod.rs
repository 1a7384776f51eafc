//! Where each return of a LiDAR points (its mounting and field of view are in
//! [`SensorModel`]).

mod pattern;

use aeos_types::{ScanPattern, SensorModel};
use glam::DVec3;

pub use pattern::{mid360_direction, rosette_direction};

/// The unit direction, in the LiDAR frame, of return number `index` since the sensor
/// started (the patterns never repeat).
pub fn direction(model: &SensorModel, index: u64) -> DVec3 {
    match model.scan_pattern {
        ScanPattern::Mid360 => mid360_direction(index),
        ScanPattern::Rosette { half_angle_rad } => {
            rosette_direction(index, model.points_per_second, half_angle_rad)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mid360_covers_its_field_of_view_and_nothing_else() {
        let model = SensorModel::mid360_tilted();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut quadrants = [0u32; 4];
        for i in 0..20_000 {
            let d = direction(&model, i);
            assert!((d.length() - 1.0).abs() < 1e-12);
            let elevation = d.z.asin().to_degrees();
            lo = lo.min(elevation);
            hi = hi.max(elevation);
            let q =
                ((d.y.atan2(d.x) + std::f64::consts::PI) / std::f64::consts::FRAC_PI_2) as usize;
            quadrants[q.min(3)] += 1;
        }
        assert!((-7.0 - 1e-9..-6.5).contains(&lo), "{lo}");
        assert!(hi <= 52.0 + 1e-9 && hi > 51.5, "{hi}");
        for q in quadrants {
            assert!((4_700..5_300).contains(&q), "{quadrants:?}");
        }
    }

    #[test]
    fn narrow70_stays_within_35_degrees_of_its_axis() {
        let model = SensorModel::narrow70();
        let mut max_off_axis: f64 = 0.0;
        for i in 0..24_000 {
            let d = direction(&model, i);
            max_off_axis = max_off_axis.max(d.x.clamp(-1.0, 1.0).acos().to_degrees());
        }
        assert!(
            max_off_axis <= 35.0 + 1e-9 && max_off_axis > 34.0,
            "{max_off_axis}"
        );
    }

    #[test]
    fn the_rotor_turns_the_sensor_about_body_z() {
        let model = SensorModel::mid360_tilted();
        let forward = DVec3::X;
        let at_0 = model
            .mounting
            .body_from_lidar(0.0)
            .transform_vector(forward);
        let at_90 = model
            .mounting
            .body_from_lidar(std::f64::consts::FRAC_PI_2)
            .transform_vector(forward);
        assert!((at_0 - DVec3::X).length() < 1e-12);
        assert!((at_90 - DVec3::Y).length() < 1e-12);
        // The 30 deg tilt about x lifts the sensor's y axis out of the horizontal plane.
        let side = model
            .mounting
            .body_from_lidar(0.0)
            .transform_vector(DVec3::Y);
        assert!((side.z - 0.5).abs() < 1e-12, "{side:?}");
    }
}
