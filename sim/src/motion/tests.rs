//! Tests across the motion module: trajectories, their derivatives, the IMU integrated
//! back to the flight, and the real TUM trajectories.

use std::path::PathBuf;

use glam::{DQuat, DVec3};

use super::trajectory::{wrap_pi, yaw_of};
use super::*;
use crate::SimRng;

const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;

fn waypoints() -> Vec<Waypoint> {
    let w = |t_ms: u64, x: f64, y: f64, z: f64, yaw: f64| Waypoint {
        time_ns: 5 * S + t_ms * MS,
        position: DVec3::new(x, y, z),
        yaw,
    };
    vec![
        w(0, 0.0, 0.0, 1.0, 3.0),
        w(1_500, 2.0, 0.5, 1.5, -3.0), // crosses ±π: the short way round
        w(2_300, 3.0, 2.0, 1.2, -2.0),
        w(4_000, 2.0, 5.0, 2.0, 0.5),
        w(4_400, 1.6, 5.5, 2.1, 0.7),
        w(7_000, -1.0, 4.0, 1.0, 1.5),
    ]
}

/// A curved 3D path: a rising S-bend, vertices about 4 m apart.
fn curved_path() -> Vec<DVec3> {
    (0..16)
        .map(|k| {
            let k = k as f64;
            DVec3::new(
                4.0 * k,
                6.0 * (0.35 * k).sin(),
                2.0 + 1.5 * (0.25 * k).sin(),
            )
        })
        .collect()
}

#[test]
fn waypoints_are_passed_through_at_rest_at_the_ends() {
    let wps = waypoints();
    let traj = Trajectory::from_waypoints(&wps).unwrap();
    assert_eq!(traj.start_ns(), wps[0].time_ns);
    assert_eq!(traj.end_ns(), wps[5].time_ns);
    for w in &wps {
        let s = traj.state_at(w.time_ns);
        assert!(
            s.pose.translation.distance(w.position) < 1e-9,
            "{} vs {}",
            s.pose.translation,
            w.position
        );
        let yaw_err = wrap_pi(yaw_of(s.pose.rotation) - w.yaw).abs();
        assert!(yaw_err < 1e-9, "yaw error {yaw_err}");
        assert_eq!(traj.pose_at(w.time_ns), s.pose);
    }
    for t in [traj.start_ns(), traj.end_ns()] {
        let s = traj.state_at(t);
        assert!(s.velocity.length() < 1e-9 && s.acceleration.length() < 1e-9);
    }
    // The body turns the short way from 3.0 to -3.0 rad (0.28 rad through π).
    let mid = traj.state_at(wps[0].time_ns + 750 * MS);
    let yaw = yaw_of(mid.pose.rotation);
    assert!(yaw.abs() > 2.9, "turned the long way: yaw {yaw}");
    // Clamped outside.
    assert_eq!(traj.state_at(0), traj.state_at(traj.start_ns()));
    assert_eq!(traj.pose_at(u64::MAX), traj.pose_at(traj.end_ns()));
}

/// Velocity, acceleration, angular velocity and angular acceleration against central
/// differences of position, velocity, attitude and angular velocity.
fn check_derivatives(traj: &Trajectory, label: &str) {
    let h = 1_000u64; // 1 µs
    let hs = h as f64 * 1e-9;
    let mut worst = [0.0f64; 4];
    let n = 400;
    for k in 1..n {
        let t = traj.start_ns() + (traj.end_ns() - traj.start_ns()) / n * k;
        let (a, s, b) = (traj.state_at(t - h), traj.state_at(t), traj.state_at(t + h));
        let v_fd = (b.pose.translation - a.pose.translation) / (2.0 * hs);
        let a_fd = (b.velocity - a.velocity) / (2.0 * hs);
        // Small-angle log of the relative rotation (glam's to_scaled_axis rounds tiny angles
        // to zero): 2 · vector part, sign-fixed.
        let rel = a.pose.rotation.inverse() * b.pose.rotation;
        let w_fd = 2.0 * rel.xyz() * rel.w.signum() / (2.0 * hs);
        let al_fd = (b.angular_velocity - a.angular_velocity) / (2.0 * hs);
        let errs = [
            (v_fd - s.velocity).length(),
            (a_fd - s.acceleration).length(),
            (w_fd - s.angular_velocity).length(),
            (al_fd - s.angular_acceleration).length(),
        ];
        for i in 0..4 {
            worst[i] = worst[i].max(errs[i]);
        }
        assert_eq!(traj.pose_at(t), s.pose, "pose_at differs from state_at");
    }
    eprintln!(
        "{label}: finite-difference errors: velocity {:.1e} m/s, acceleration {:.1e} m/s², \
         angular velocity {:.1e} rad/s, angular acceleration {:.1e} rad/s²",
        worst[0], worst[1], worst[2], worst[3]
    );
    assert!(worst[0] < 1e-6, "{label}: velocity {}", worst[0]);
    assert!(worst[1] < 1e-6, "{label}: acceleration {}", worst[1]);
    assert!(worst[2] < 1e-6, "{label}: angular velocity {}", worst[2]);
    assert!(
        worst[3] < 1e-5,
        "{label}: angular acceleration {}",
        worst[3]
    );
}

#[test]
fn derivatives_match_finite_differences() {
    check_derivatives(
        &Trajectory::from_waypoints(&waypoints()).unwrap(),
        "waypoints",
    );
    check_derivatives(
        &Trajectory::along_path(&curved_path(), 3.0, 2.0, 0).unwrap(),
        "along_path",
    );
}

#[test]
fn constant_waypoints_read_gravity_exactly_and_no_rotation() {
    let p = DVec3::new(3.0, -2.0, 1.5);
    let up = DVec3::new(0.0, 0.0, GRAVITY);
    let mut worst = 0.0f64;
    for yaw in [0.0, 0.7, -2.5] {
        let wps: Vec<Waypoint> = (0..3)
            .map(|i| Waypoint {
                time_ns: i * S,
                position: p,
                yaw,
            })
            .collect();
        let traj = Trajectory::from_waypoints(&wps).unwrap();
        let mut imu = ImuSynth::new(200.0, ImuNoise::NONE, SimRng::new(0));
        for k in 0..=400 {
            let s = traj.state_at(k * 5 * MS);
            assert_eq!(s.pose.translation, p);
            assert_eq!((s.velocity, s.acceleration), (DVec3::ZERO, DVec3::ZERO));
            let (accel, gyro) = imu.sample(&s);
            assert_eq!(gyro, DVec3::ZERO);
            if yaw == 0.0 {
                // Identity attitude: bit-exact.
                assert_eq!(accel, up, "at sample {k}");
            }
            // Otherwise rotating by a quaternion whose norm is 1 only to rounding costs an ulp
            // or two on z; x and y stay exactly zero.
            assert_eq!((accel.x, accel.y), (0.0, 0.0));
            worst = worst.max((accel.z - GRAVITY).abs());
        }
    }
    eprintln!("at rest: |accel_z - g| <= {worst:.1e} m/s² over yaws 0, 0.7, -2.5 rad");
    assert!(worst <= 4.0 * f64::EPSILON * GRAVITY, "{worst}");
}

#[test]
fn invalid_waypoints_name_the_index() {
    let mut w = waypoints();
    w[2].position.y = f64::NAN;
    let e = Trajectory::from_waypoints(&w).unwrap_err();
    assert!(
        matches!(
            e,
            TrajectoryError::NonFinite {
                index: 2,
                field: "position"
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("waypoint 2"), "{e}");

    let mut w = waypoints();
    w[4].yaw = f64::INFINITY;
    assert!(matches!(
        Trajectory::from_waypoints(&w).unwrap_err(),
        TrajectoryError::NonFinite {
            index: 4,
            field: "yaw"
        }
    ));

    let mut w = waypoints();
    w[3].time_ns = w[2].time_ns;
    let e = Trajectory::from_waypoints(&w).unwrap_err();
    assert!(
        matches!(e, TrajectoryError::NonIncreasingTime { index: 3, .. }),
        "{e}"
    );

    let w = waypoints();
    assert!(matches!(
        Trajectory::from_waypoints(&w[..1]).unwrap_err(),
        TrajectoryError::TooFewWaypoints { count: 1, .. }
    ));
    assert!(Trajectory::from_waypoints(&[]).is_err());

    let path = curved_path();
    assert!(matches!(
        Trajectory::along_path(&path, 0.0, 2.0, 0).unwrap_err(),
        TrajectoryError::InvalidParameter { name: "speed", .. }
    ));
    assert!(matches!(
        Trajectory::along_path(&path, 3.0, f64::NAN, 0).unwrap_err(),
        TrajectoryError::InvalidParameter {
            name: "max_accel",
            ..
        }
    ));
    assert!(matches!(
        Trajectory::along_path(&[DVec3::ONE; 4], 3.0, 2.0, 0).unwrap_err(),
        TrajectoryError::DegeneratePath
    ));
    let mut bad = path.clone();
    bad[7].z = f64::NAN;
    assert!(matches!(
        Trajectory::along_path(&bad, 3.0, 2.0, 0).unwrap_err(),
        TrajectoryError::NonFinite { index: 7, .. }
    ));

    let sample = |t: f64| TumSample {
        time_s: t,
        position: DVec3::ZERO,
        orientation: DQuat::IDENTITY,
    };
    let e = Trajectory::from_tum(&[sample(1.0), sample(2.0), sample(2.0)]).unwrap_err();
    assert!(
        matches!(e, TrajectoryError::NonIncreasingTime { index: 2, .. }),
        "{e}"
    );
    let e = Trajectory::from_tum(&[sample(1.0), sample(f64::NAN)]).unwrap_err();
    assert!(
        matches!(
            e,
            TrajectoryError::NonFinite {
                index: 1,
                field: "time"
            }
        ),
        "{e}"
    );
    let e = Trajectory::from_tum(&[sample(-1.0), sample(1.0)]).unwrap_err();
    assert!(
        matches!(e, TrajectoryError::TimeOutOfRange { index: 0, .. }),
        "{e}"
    );
}

#[test]
fn along_path_flies_the_path_at_speed_with_yaw_along_travel() {
    let path = curved_path();
    let (speed, max_accel) = (3.0, 2.0);
    let start = 7 * S;
    let traj = Trajectory::along_path(&path, speed, max_accel, start).unwrap();
    assert_eq!(traj.start_ns(), start);
    let polyline: f64 = path.windows(2).map(|w| w[0].distance(w[1])).sum();
    let length = traj.length_m();
    assert!(
        length > polyline && length < 1.05 * polyline,
        "{length} vs {polyline}"
    );
    // Ramps of max(2 s, 1.875 · 3 / 2 s) = 2.8125 s: duration = L / v + ramp.
    let expect = length / speed + 2.8125;
    assert!(
        (traj.duration_s() - expect).abs() < 1e-3,
        "{} vs {expect}",
        traj.duration_s()
    );

    let first = traj.state_at(start);
    let last = traj.state_at(traj.end_ns());
    assert!(first.pose.translation.distance(path[0]) < 1e-9);
    assert!(last.pose.translation.distance(path[15]) < 1e-9);
    assert!(first.velocity.length() < 1e-9 && last.velocity.length() < 1e-9);

    // Every vertex is visited.
    let step = 100_000; // 0.1 ms
    let mut nearest = vec![f64::INFINITY; path.len()];
    let mut t = start;
    while t <= traj.end_ns() {
        let p = traj.pose_at(t).translation;
        for (n, v) in nearest.iter_mut().zip(&path) {
            *n = n.min(p.distance(*v));
        }
        t += step;
    }
    let worst_vertex = nearest.iter().copied().fold(0.0, f64::max);
    assert!(
        worst_vertex < 2e-3,
        "a vertex is {worst_vertex} m from the flight"
    );

    // Speed, along-track acceleration and yaw against the direction of travel.
    let (mut max_speed, mut max_along, mut max_yaw_err, mut max_lateral) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut cruise_min = f64::INFINITY;
    let mut t = start;
    while t <= traj.end_ns() {
        let s = traj.state_at(t);
        let v = s.velocity.length();
        max_speed = max_speed.max(v);
        if v > 1e-3 {
            let along = s.acceleration.dot(s.velocity) / v;
            max_along = max_along.max(along.abs());
            max_lateral = max_lateral.max((s.acceleration - along * s.velocity / v).length());
        }
        let into = (t - start) as f64 * 1e-9;
        let to_end = (traj.end_ns() - t) as f64 * 1e-9;
        if into > 2.8125 && to_end > 2.8125 {
            cruise_min = cruise_min.min(v);
            let heading = s.velocity.y.atan2(s.velocity.x);
            max_yaw_err = max_yaw_err.max(wrap_pi(yaw_of(s.pose.rotation) - heading).abs());
        }
        t += 10 * MS;
    }
    eprintln!(
        "along_path: {length:.2} m in {:.2} s, speed {cruise_min:.4}..{max_speed:.4} m/s in cruise, \
         along-track accel <= {max_along:.3} m/s², lateral <= {max_lateral:.3} m/s², \
         yaw - heading <= {:.3}°, vertices within {:.2e} m",
        traj.duration_s(),
        max_yaw_err.to_degrees(),
        worst_vertex
    );
    assert!(
        (max_speed - speed).abs() < 0.02 * speed,
        "max speed {max_speed}"
    );
    assert!(
        (cruise_min - speed).abs() < 0.02 * speed,
        "cruise speed {cruise_min}"
    );
    assert!(
        max_along < 1.05 * max_accel,
        "along-track acceleration {max_along}"
    );
    assert!(
        max_yaw_err < 2f64.to_radians(),
        "yaw error {}°",
        max_yaw_err.to_degrees()
    );

    // A vertical climb keeps its heading; a short path lowers the peak speed.
    let climb = [
        DVec3::ZERO,
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(1.0, 1.0, 5.0),
    ];
    let c = Trajectory::along_path(&climb, 1.0, 1.0, 0).unwrap();
    let s = c.state_at(c.end_ns() - S / 2);
    assert!(s.pose.is_finite() && s.angular_velocity.is_finite());
    let short = Trajectory::along_path(&[DVec3::ZERO, DVec3::X], 5.0, 2.0, 0).unwrap();
    let mid = short.state_at(short.end_ns() / 2);
    assert!((short.length_m() - 1.0).abs() < 1e-9);
    assert!(mid.velocity.length() < 5.0 * 0.2, "{}", mid.velocity);
    assert!((mid.pose.translation - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-9);
}

#[test]
fn windows_and_shifts_are_the_same_flight() {
    let traj = Trajectory::along_path(&curved_path(), 3.0, 2.0, 100 * S).unwrap();
    let (a, b) = (traj.start_ns() + 3 * S + 123, traj.start_ns() + 13 * S);
    let w = traj.window(a, b).unwrap();
    assert_eq!((w.start_ns(), w.end_ns()), (a, b));
    for k in 0..=100 {
        let t = a + (b - a) / 100 * k;
        assert_eq!(w.state_at(t), traj.state_at(t));
    }
    assert_eq!(w.state_at(0), traj.state_at(a));
    let rest = traj.window(b, traj.end_ns()).unwrap();
    let head = traj.window(traj.start_ns(), a).unwrap();
    let sum = head.length_m() + w.length_m() + rest.length_m();
    assert!(
        (sum - traj.length_m()).abs() < 1e-6,
        "{sum} vs {}",
        traj.length_m()
    );

    let shifted = w.starting_at(0);
    assert_eq!((shifted.start_ns(), shifted.end_ns()), (0, b - a));
    for k in 0..=100 {
        let t = (b - a) / 100 * k;
        assert_eq!(shifted.state_at(t), w.state_at(a + t));
    }
    for (from, to) in [(a, a), (b, a), (0, a), (a, traj.end_ns() + 1)] {
        assert!(matches!(
            traj.window(from, to),
            Err(TrajectoryError::Window { .. })
        ));
    }
}

/// Strapdown integration of IMU samples at 200 Hz: attitude by the quaternion exponential
/// of the coning-corrected rotation increment, velocity and position by Simpson's rule on
/// `R f + g_vec` (exact for a quadratic acceleration), with the samples linear in between.
#[test]
fn strapdown_integration_of_the_imu_reproduces_the_flight() {
    let traj = Trajectory::along_path(&curved_path(), 3.0, 2.0, 2 * S).unwrap();
    let rate = 200.0;
    let mut imu = ImuSynth::new(rate, ImuNoise::NONE, SimRng::new(1));
    let dt_ns = imu.period_ns();
    let dt = dt_ns as f64 * 1e-9;
    let steps = 2_000; // 10 s
    let t0 = traj.start_ns();
    let samples: Vec<(DVec3, DVec3)> = (0..=steps)
        .map(|k| imu.sample(&traj.state_at(t0 + k * dt_ns)))
        .collect();
    let g_vec = DVec3::new(0.0, 0.0, -GRAVITY);
    let increment =
        |w0: DVec3, w1: DVec3, h: f64| (w0 + w1) * 0.5 * h + w0.cross(w1) * h * h / 12.0;

    let s0 = traj.state_at(t0);
    let (mut q, mut v, mut p) = (s0.pose.rotation, s0.velocity, s0.pose.translation);
    let (mut worst_pos, mut worst_att) = (0.0f64, 0.0f64);
    for k in 0..steps as usize {
        let ((f0, w0), (f1, w1)) = (samples[k], samples[k + 1]);
        let (fm, wm) = ((f0 + f1) * 0.5, (w0 + w1) * 0.5);
        let q_mid = (q * DQuat::from_scaled_axis(increment(w0, wm, 0.5 * dt))).normalize();
        let q_end = (q * DQuat::from_scaled_axis(increment(w0, w1, dt))).normalize();
        let a0 = q * f0 + g_vec;
        let am = q_mid * fm + g_vec;
        let a1 = q_end * f1 + g_vec;
        p += v * dt + (a0 + 2.0 * am) * dt * dt / 6.0;
        v += (a0 + 4.0 * am + a1) * dt / 6.0;
        q = q_end;
        let truth = traj.state_at(t0 + (k as u64 + 1) * dt_ns);
        worst_pos = worst_pos.max(p.distance(truth.pose.translation));
        worst_att = worst_att.max(q.angle_between(truth.pose.rotation));
    }
    let end = traj.state_at(t0 + steps * dt_ns);
    eprintln!(
        "strapdown over 10 s ({:.1} m): position error <= {:.2e} m, attitude error <= {:.2e}°, \
         final velocity error {:.2e} m/s",
        traj.window(t0, t0 + steps * dt_ns).unwrap().length_m(),
        worst_pos,
        worst_att.to_degrees(),
        v.distance(end.velocity)
    );
    assert!(worst_pos < 0.01, "position error {worst_pos} m");
    assert!(
        worst_att.to_degrees() < 0.1,
        "attitude error {}°",
        worst_att.to_degrees()
    );
}

fn shared_trajectories() -> Option<PathBuf> {
    let dir = std::env::var_os("AEOS_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data")))
        .join("trajectories");
    dir.is_dir().then_some(dir)
}

#[test]
fn real_tum_trajectories_are_resampled_through_their_samples() {
    let Some(dir) = shared_trajectories() else {
        eprintln!("SKIPPED: ../shared/data/trajectories is absent (set AEOS_SHARED_DATA)");
        return;
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let name = p.file_name().unwrap().to_string_lossy();
            (name.starts_with("ctu_") && name.ends_with(".txt"))
                || name == "freiburg1_xyz-groundtruth.txt"
        })
        .collect();
    files.sort();
    if files.is_empty() {
        eprintln!(
            "SKIPPED: no ctu_*.txt or freiburg1_xyz-groundtruth.txt in {}",
            dir.display()
        );
        return;
    }
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let samples = read_tum(path).unwrap();
        let traj = Trajectory::from_tum(&samples).unwrap();
        let stats = flight_stats(&traj, &samples);
        eprintln!("{name}: {} samples; from_tum: {stats}", samples.len());
        assert!(
            stats.fit < 0.01,
            "{name}: a sample is {} m off the spline",
            stats.fit
        );
        assert!(
            traj.length_m() >= stats.polyline * (1.0 - 1e-9),
            "{name}: shorter than its polyline"
        );
        if name.starts_with("ctu_") {
            // A drone's flight: plausible speeds and tilts, not spline ringing.
            assert!(stats.max_speed < 4.0, "{name}: {stats}");
            assert!(stats.max_tilt_deg < 35.0, "{name}: {stats}");
            assert!(traj.length_m() < 1.3 * stats.polyline, "{name}: {stats}");
        } else {
            // Motion capture at 100 Hz: interpolating its millimetre noise gives absurd
            // accelerations; the smoothed variant is the one to fly.
            let smooth = Trajectory::from_tum_smoothed(&samples, 0.1).unwrap();
            let s = flight_stats(&smooth, &samples);
            eprintln!("{name}: from_tum_smoothed(σ = 0.1 s): {s}");
            assert!(s.fit < 0.02, "{name}: {s}");
            assert!(s.max_accel < stats.max_accel / 5.0, "{name}: {s}");
        }
    }
}

struct FlightStats {
    duration: f64,
    length: f64,
    polyline: f64,
    max_speed: f64,
    max_accel: f64,
    max_tilt_deg: f64,
    max_rate_deg: f64,
    fit: f64,
    attitude_diff_deg: f64,
}

impl std::fmt::Display for FlightStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:.1} s, length {:.1} m (polyline {:.1} m), mean speed {:.2} m/s; max speed {:.2} m/s, \
             max accel {:.2} m/s², max tilt {:.1}°, max rate {:.1}°/s; samples fitted within \
             {:.1e} m; mean attitude difference to the file {:.1}°",
            self.duration,
            self.length,
            self.polyline,
            self.length / self.duration,
            self.max_speed,
            self.max_accel,
            self.max_tilt_deg,
            self.max_rate_deg,
            self.fit,
            self.attitude_diff_deg
        )
    }
}

fn flight_stats(traj: &Trajectory, samples: &[TumSample]) -> FlightStats {
    let polyline = samples
        .windows(2)
        .map(|w| w[0].position.distance(w[1].position))
        .sum();
    let (mut fit, mut attitude) = (0.0f64, 0.0);
    for s in samples {
        let pose = traj.pose_at((s.time_s * 1e9).round() as u64);
        fit = fit.max(pose.translation.distance(s.position));
        attitude += pose.rotation.angle_between(s.orientation);
    }
    let (mut vmax, mut amax, mut tilt, mut wmax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut t = traj.start_ns();
    while t <= traj.end_ns() {
        let s = traj.state_at(t);
        vmax = vmax.max(s.velocity.length());
        amax = amax.max(s.acceleration.length());
        tilt = tilt.max((s.pose.rotation * DVec3::Z).angle_between(DVec3::Z));
        wmax = wmax.max(s.angular_velocity.length());
        t += 10 * MS;
    }
    FlightStats {
        duration: traj.duration_s(),
        length: traj.length_m(),
        polyline,
        max_speed: vmax,
        max_accel: amax,
        max_tilt_deg: tilt.to_degrees(),
        max_rate_deg: wmax.to_degrees(),
        fit,
        attitude_diff_deg: (attitude / samples.len() as f64).to_degrees(),
    }
}
