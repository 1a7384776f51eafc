//! IMU-only propagation, noise off, follows the simulator's true flight.

use aeos_lio::propagation::{Covariance, ImuNoiseDensity, NavState, PropagationError, Propagator};
use aeos_sim::motion::{ImuNoise, ImuSynth, Trajectory};
use aeos_sim::SimRng;
use aeos_types::Imu;
use glam::DVec3;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

const START: u64 = 1_000_000_000_000;

fn to_na(v: DVec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn imu_sample(t: u64, accel: DVec3, gyro: DVec3) -> Imu {
    let mut imu: Imu = bytemuck::Zeroable::zeroed();
    imu.time_ns = t;
    imu.accel = accel.to_array();
    imu.gyro = gyro.to_array();
    imu
}

#[test]
fn imu_only_propagation_matches_the_true_flight_with_noise_off() {
    let path: Vec<DVec3> = (0..40)
        .map(|i| {
            let s = i as f64 * 2.0;
            DVec3::new(s, 6.0 * (s / 15.0).sin(), 1.0 + 0.8 * (s / 11.0).sin())
        })
        .collect();
    let truth = Trajectory::along_path(&path, 3.0, 1.0, START).expect("trajectory");
    let mut imu = ImuSynth::new(200.0, ImuNoise::NONE, SimRng::new(1));
    let start = truth.state_at(START);
    let q = start.pose.rotation;
    let state = NavState {
        rotation: UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
        position: to_na(start.pose.translation),
        velocity: to_na(start.velocity),
        gyro_bias: Vector3::zeros(),
        accel_bias: Vector3::zeros(),
    };
    let mut propagator = Propagator::new(
        state,
        Covariance::identity() * 1e-6,
        START,
        ImuNoiseDensity::default(),
        50_000_000,
    );
    let period = 5_000_000;
    let mut worst_position: f64 = 0.0;
    let mut worst_angle: f64 = 0.0;
    for k in 0..=2000u64 {
        let t = START + k * period;
        let (accel, gyro) = imu.sample(&truth.state_at(t));
        propagator
            .propagate(&imu_sample(t, accel, gyro))
            .expect("propagate");
        let true_pose = truth.pose_at(t);
        let error = (propagator.state.position - to_na(true_pose.translation)).norm();
        let tq = true_pose.rotation;
        let true_rotation =
            UnitQuaternion::from_quaternion(Quaternion::new(tq.w, tq.x, tq.y, tq.z));
        worst_position = worst_position.max(error);
        worst_angle = worst_angle.max(propagator.state.rotation.angle_to(&true_rotation));
    }
    eprintln!(
        "10 s of IMU only: position error {:.2} mm, attitude {:.5} deg",
        worst_position * 1e3,
        worst_angle.to_degrees()
    );
    assert!(worst_position < 0.01, "{worst_position} m");
    assert!(
        worst_angle.to_degrees() < 0.1,
        "{} deg",
        worst_angle.to_degrees()
    );
    let p = propagator.covariance;
    assert!((p - p.transpose()).norm() < 1e-12);
    assert!(
        p.symmetric_eigenvalues().iter().all(|&e| e > 0.0),
        "covariance stays positive definite"
    );
    assert!(
        p[(3, 3)] > 1e-6,
        "position uncertainty grows without measurements"
    );
}

#[test]
fn bad_imu_samples_are_refused_and_change_nothing() {
    let state = NavState {
        rotation: UnitQuaternion::identity(),
        position: Vector3::zeros(),
        velocity: Vector3::zeros(),
        gyro_bias: Vector3::zeros(),
        accel_bias: Vector3::zeros(),
    };
    let mut p = Propagator::new(
        state,
        Covariance::identity(),
        START,
        ImuNoiseDensity::default(),
        50_000_000,
    );
    let rest = DVec3::new(0.0, 0.0, 9.80665);
    p.propagate(&imu_sample(START, rest, DVec3::ZERO))
        .expect("first");
    p.propagate(&imu_sample(START + 5_000_000, rest, DVec3::ZERO))
        .expect("second");
    let before = p.state;
    let err = p
        .propagate(&imu_sample(START + 1_000_000, rest, DVec3::ZERO))
        .unwrap_err();
    assert!(matches!(err, PropagationError::OutOfOrder { .. }), "{err}");
    let err = p
        .propagate(&imu_sample(
            START + 10_000_000,
            DVec3::new(f64::NAN, 0.0, 0.0),
            DVec3::ZERO,
        ))
        .unwrap_err();
    assert!(err.to_string().contains("accel"), "{err}");
    assert_eq!(p.state, before);
    let err = p
        .propagate(&imu_sample(START + 500_000_000, rest, DVec3::ZERO))
        .unwrap_err();
    assert!(matches!(err, PropagationError::Gap { .. }), "{err}");
    assert!(err.to_string().contains("ms"), "{err}");
    // At rest, a level IMU keeps the state still.
    p.propagate(&imu_sample(START + 505_000_000, rest, DVec3::ZERO))
        .expect("after the gap");
    assert!(p.state.position.norm() < 1e-12 && p.state.velocity.norm() < 1e-12);
}
