//! The iterated point-to-plane update: a known offset is removed, and a degenerate scene
//! leaves the unconstrained directions alone.

use aeos_lio::propagation::{Covariance, NavState};
use aeos_lio::update::{iterated_update, UpdateConfig, UpdateError, UpdateScratch};
use aeos_lio::voxel_map::{VoxelMap, VoxelMapConfig};
use glam::DVec3;
use nalgebra::{UnitQuaternion, Vector3};

/// Points every 0.1 m on the patches: floor z = 0, wall x = 5, wall y = 4 (each 10 x 10 m).
fn planes(floor: bool, walls: bool) -> Vec<DVec3> {
    let mut points = Vec::new();
    for i in 0..100 {
        for j in 0..100 {
            let (a, b) = (-5.0 + i as f64 * 0.1, -5.0 + j as f64 * 0.1);
            if floor {
                points.push(DVec3::new(a, b, 0.0));
            }
            if walls {
                points.push(DVec3::new(5.0, a, b + 5.0));
                points.push(DVec3::new(a, 4.0, b + 5.0));
            }
        }
    }
    points
}

fn truth() -> NavState {
    NavState {
        rotation: UnitQuaternion::from_euler_angles(0.02, -0.01, 0.3),
        position: Vector3::new(0.5, -0.3, 1.5),
        velocity: Vector3::zeros(),
        gyro_bias: Vector3::zeros(),
        accel_bias: Vector3::zeros(),
    }
}

/// Every 7th map point, seen in the body frame from the true pose.
fn scan_of(points: &[DVec3], state: &NavState) -> Vec<DVec3> {
    let inverse = state.rotation.inverse();
    points
        .iter()
        .step_by(7)
        .map(|p| {
            let b = inverse * (Vector3::new(p.x, p.y, p.z) - state.position);
            DVec3::new(b.x, b.y, b.z)
        })
        .collect()
}

fn map_of(points: &[DVec3]) -> VoxelMap {
    let mut map = VoxelMap::new(VoxelMapConfig {
        min_point_spacing: 0.05,
        max_points_per_voxel: 40,
        ..VoxelMapConfig::default()
    });
    map.insert(points);
    map
}

fn loose_prior() -> Covariance {
    let mut p = Covariance::identity();
    for i in 0..3 {
        p[(i, i)] = 0.05; // rad^2
        p[(3 + i, 3 + i)] = 1.0; // m^2
    }
    p
}

#[test]
fn a_single_update_removes_a_known_offset() {
    let points = planes(true, true);
    let map = map_of(&points);
    let truth = truth();
    let scan = scan_of(&points, &truth);
    let mut state = truth;
    state.position += Vector3::new(0.3, -0.2, 0.15);
    state.rotation *= UnitQuaternion::from_euler_angles(0.0, 0.0, 2f64.to_radians());
    let mut covariance = loose_prior();
    // A 0.4 m error is far more than one IMU-predicted scan makes: search 1 m around.
    let config = UpdateConfig {
        max_iterations: 10,
        convergence: 1e-7,
        max_neighbour_distance: 1.0,
        ..UpdateConfig::default()
    };
    let report = iterated_update(
        &mut state,
        &mut covariance,
        &scan,
        &map,
        &config,
        &mut UpdateScratch::default(),
    )
    .expect("update");
    let position_error = (state.position - truth.position).norm();
    let angle_error = state.rotation.angle_to(&truth.rotation).to_degrees();
    eprintln!(
        "{report:?}\nposition error {:.3} mm, angle {angle_error:.4} deg",
        position_error * 1e3
    );
    assert!(report.converged, "{report:?}");
    assert_eq!(report.degenerate_count, 0);
    assert!(position_error < 1e-3, "{position_error}");
    assert!(angle_error < 0.01, "{angle_error}");
    assert!(
        covariance[(3, 3)] < 1e-3,
        "the update shrinks the position uncertainty"
    );
}

#[test]
fn a_floor_alone_constrains_height_roll_and_pitch_and_nothing_else() {
    let points = planes(true, false);
    let map = map_of(&points);
    let truth = truth();
    let scan = scan_of(&points, &truth);
    let mut state = truth;
    state.position += Vector3::new(0.3, 0.2, 0.1);
    let mut covariance = loose_prior();
    let config = UpdateConfig {
        max_iterations: 10,
        ..UpdateConfig::default()
    };
    let report = iterated_update(
        &mut state,
        &mut covariance,
        &scan,
        &map,
        &config,
        &mut UpdateScratch::default(),
    )
    .expect("update");
    eprintln!("{report:?}");
    assert_eq!(
        report.degenerate_count, 3,
        "x, y and yaw are unconstrained by a floor"
    );
    assert!(
        (state.position.z - truth.position.z).abs() < 1e-3,
        "height is corrected"
    );
    let drift =
        (state.position.xy() - truth.position.xy() - nalgebra::Vector2::new(0.3, 0.2)).norm();
    assert!(
        drift < 1e-6,
        "the update must not move along the floor: {drift}"
    );
}

#[test]
fn an_empty_map_is_reported() {
    let map = map_of(&[]);
    let mut state = truth();
    let mut covariance = loose_prior();
    let scan = vec![DVec3::new(1.0, 0.0, 0.0)];
    let err = iterated_update(
        &mut state,
        &mut covariance,
        &scan,
        &map,
        &UpdateConfig::default(),
        &mut UpdateScratch::default(),
    )
    .unwrap_err();
    assert_eq!(err, UpdateError::NoMatches { points: 1 });
}
