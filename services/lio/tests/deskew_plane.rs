//! Deskewing a simulated scan from a rotor at 8 rad/s on a body flying at ~3 m/s while
//! turning: the wall comes out flat with deskew and smeared without.

use aeos_lio::deskew::{deskew, BodyMotion};
use aeos_sim::lidar::direction;
use aeos_sim::motion::{Motor, MotorLimits, Trajectory, Waypoint};
use aeos_types::{LidarScan, ScanPoint, SensorModel};
use glam::DVec3;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::f64::consts::TAU;

const WALL_X: f64 = 6.0;
const FLOOR_Z: f64 = -1.5;
const POINTS: u32 = 20_000;
const POINT_PERIOD_NS: u32 = 5_000;
const SCAN_START_NS: u64 = 2_000_000_000;
const SCAN_NS: u64 = 100_000_000;

#[derive(Clone, Copy, PartialEq)]
enum Surface {
    Wall,
    Floor,
}

/// RMS distance to the least-squares plane, and RMS distance to the true wall x = 6 m.
fn plane_rms(points: &[DVec3]) -> (f64, f64) {
    let n = points.len() as f64;
    let centroid = points.iter().fold(DVec3::ZERO, |a, p| a + *p) / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = *p - centroid;
        let v = Vector3::new(d.x, d.y, d.z);
        cov += v * v.transpose();
    }
    let eigen = SymmetricEigen::new(cov / n);
    let (k, _) = eigen
        .eigenvalues
        .iter()
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |best, (i, &e)| if e < best.1 { (i, e) } else { best },
        );
    let normal = eigen.eigenvectors.column(k);
    let normal = DVec3::new(normal[0], normal[1], normal[2]);
    let fit = (points
        .iter()
        .map(|p| (*p - centroid).dot(normal).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let truth = (points.iter().map(|p| (p.x - WALL_X).powi(2)).sum::<f64>() / n).sqrt();
    (fit, truth)
}

#[test]
fn deskew_flattens_a_wall_seen_from_a_turning_rotor_in_flight() {
    let model = SensorModel::mid360_tilted();
    let extrinsics = model.mounting;
    let s = 1_000_000_000u64;
    let trajectory = Trajectory::from_waypoints(&[
        Waypoint {
            time_ns: 0,
            position: DVec3::new(-8.0, 0.0, 0.0),
            yaw: 0.0,
        },
        Waypoint {
            time_ns: s,
            position: DVec3::new(-7.0, 0.0, 0.1),
            yaw: 0.2,
        },
        Waypoint {
            time_ns: 2 * s,
            position: DVec3::new(-4.0, 0.3, 0.2),
            yaw: 0.8,
        },
        Waypoint {
            time_ns: 3 * s,
            position: DVec3::new(-1.0, 0.6, 0.2),
            yaw: 1.4,
        },
        Waypoint {
            time_ns: 4 * s,
            position: DVec3::new(0.0, 0.6, 0.2),
            yaw: 1.6,
        },
    ])
    .unwrap();
    let end_ns = SCAN_START_NS + SCAN_NS;
    let mid = trajectory.state_at(SCAN_START_NS + SCAN_NS / 2);
    let (speed, yaw_rate) = (mid.velocity.length(), mid.angular_velocity.z);
    println!("body speed {speed:.2} m/s, yaw rate {yaw_rate:.2} rad/s");
    assert!(speed > 2.5 && yaw_rate.abs() > 0.3, "{speed} {yaw_rate}");

    let mut motor = Motor::new(MotorLimits::default(), 0.0, 0);
    motor.command(0, 8.0);
    motor.advance(end_ns);
    assert!((motor.speed_at(SCAN_START_NS) - 8.0).abs() < 1e-9);

    // Cast every return against the wall and the floor, no range noise.
    let mut scan: Box<LidarScan> = bytemuck::zeroed_box();
    scan.start_time_ns = SCAN_START_NS;
    scan.end_time_ns = end_ns;
    let mut surfaces = Vec::new();
    for i in 0..POINTS {
        let offset_ns = i * POINT_PERIOD_NS;
        let t = SCAN_START_NS + offset_ns as u64;
        let theta = motor.angle_at(t);
        let world_from_lidar = trajectory
            .pose_at(t)
            .compose(&model.mounting.body_from_lidar(theta));
        let origin = world_from_lidar.translation;
        let direction = world_from_lidar.transform_vector(direction(&model, i as u64));
        let mut best: Option<(f64, Surface)> = None;
        for (range, surface) in [
            ((WALL_X - origin.x) / direction.x, Surface::Wall),
            ((FLOOR_Z - origin.z) / direction.z, Surface::Floor),
        ] {
            let valid = range.is_finite() && range > model.min_range_m && range < model.max_range_m;
            if valid && best.is_none_or(|(r, _)| range < r) {
                best = Some((range, surface));
            }
        }
        let Some((range, surface)) = best else {
            continue;
        };
        let p_world = origin + direction * range;
        let p_lidar = world_from_lidar.inverse().transform_point(p_world);
        let k = scan.len as usize;
        scan.points[k] = ScanPoint {
            x: p_lidar.x as f32,
            y: p_lidar.y as f32,
            z: p_lidar.z as f32,
            intensity: 1.0,
            offset_ns,
            rotor_angle: theta.rem_euclid(TAU) as f32,
        };
        scan.len += 1;
        surfaces.push(surface);
    }
    let walls = surfaces.iter().filter(|&&s| s == Surface::Wall).count();
    println!(
        "{} returns: {walls} on the wall, {} on the floor",
        scan.len,
        surfaces.len() - walls
    );
    assert!(walls > 2_000, "{walls}");

    // The true body poses every 5 ms over the scan.
    let mut motion = BodyMotion::new();
    for k in 0..=20u64 {
        let t = SCAN_START_NS + k * 5_000_000;
        motion.push(t, trajectory.pose_at(t)).unwrap();
    }
    let world_from_body_end = trajectory.pose_at(end_ns);

    // (1) Deskewed to the scan end, then to the world with the end pose.
    let mut out = Vec::new();
    let stats = deskew(&scan, &motion, &extrinsics, end_ns, &mut out);
    assert_eq!(stats.written, scan.len as usize);
    assert_eq!((stats.skipped_nonfinite, stats.extrapolated), (0, 0));
    assert!(!stats.reference_extrapolated);
    let wall_of = |points: &[DVec3]| -> Vec<DVec3> {
        points
            .iter()
            .zip(&surfaces)
            .filter(|(_, &s)| s == Surface::Wall)
            .map(|(p, _)| *p)
            .collect()
    };
    let deskewed: Vec<DVec3> = out
        .iter()
        .map(|p| world_from_body_end.transform_point(*p))
        .collect();
    let (rms_deskewed, truth_deskewed) = plane_rms(&wall_of(&deskewed));
    let floor_deskewed = {
        let f: Vec<f64> = deskewed
            .iter()
            .zip(&surfaces)
            .filter(|(_, &s)| s == Surface::Floor)
            .map(|(p, _)| p.z - FLOOR_Z)
            .collect();
        (f.iter().map(|d| d * d).sum::<f64>() / f.len() as f64).sqrt()
    };

    // (2) Without deskew: every point with the end pose and the rotor angle at the end.
    let theta_end = motor.angle_at(end_ns).rem_euclid(TAU) as f32 as f64;
    let world_from_lidar_end = world_from_body_end.compose(&extrinsics.body_from_lidar(theta_end));
    let raw: Vec<DVec3> = scan
        .points()
        .iter()
        .map(|p| {
            world_from_lidar_end.transform_point(DVec3::new(p.x as f64, p.y as f64, p.z as f64))
        })
        .collect();
    let (rms_raw, truth_raw) = plane_rms(&wall_of(&raw));

    // (3) For scale: each point's own rotor angle but the end body pose for all (the body's
    // motion alone left uncorrected).
    let rotor_only: Vec<DVec3> = scan
        .points()
        .iter()
        .map(|p| {
            let p_lidar = DVec3::new(p.x as f64, p.y as f64, p.z as f64);
            let body_from_lidar = extrinsics.body_from_lidar(p.rotor_angle as f64);
            world_from_body_end.transform_point(body_from_lidar.transform_point(p_lidar))
        })
        .collect();
    let (rms_rotor_only, truth_rotor_only) = plane_rms(&wall_of(&rotor_only));

    println!(
        "wall plane-fit RMS: deskewed {:.2} um (to x = 6 m: {:.2} um), not deskewed {:.1} mm \
         (to x = 6 m: {:.1} mm), rotor angles only {:.1} mm (to x = 6 m: {:.1} mm); \
         floor RMS deskewed {:.2} um; ratio {:.0}",
        rms_deskewed * 1e6,
        truth_deskewed * 1e6,
        rms_raw * 1e3,
        truth_raw * 1e3,
        rms_rotor_only * 1e3,
        truth_rotor_only * 1e3,
        floor_deskewed * 1e6,
        rms_raw / rms_deskewed
    );
    assert!(rms_deskewed < 0.01, "{rms_deskewed}");
    assert!(truth_deskewed < 0.01, "{truth_deskewed}");
    assert!(floor_deskewed < 0.01, "{floor_deskewed}");
    assert!(rms_raw > 10.0 * rms_deskewed, "{rms_raw} vs {rms_deskewed}");
    assert!(
        truth_rotor_only > 10.0 * truth_deskewed,
        "{truth_rotor_only}"
    );
}
