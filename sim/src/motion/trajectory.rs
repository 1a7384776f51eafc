//! Smooth body trajectories in time: position, yaw and a multirotor's attitude.
//!
//! Position (per axis) and unwrapped yaw are interpolating quintic splines in time
//! ([`super::spline`]), continuous up to the fourth derivative. Roll and pitch are not
//! interpolated: they follow from the acceleration as for a multirotor, whose thrust acts
//! along body z, so `z_body ∥ a + g ẑ` (world z up, `g` = [`GRAVITY`]). The body x axis is
//! the one that makes the ZYX (yaw-pitch-roll) yaw of the attitude equal the interpolated
//! yaw: `x_body ∥ y_c × z_body` with `y_c = (-sin ψ, cos ψ, 0)`. Angular velocity and
//! acceleration are the exact derivatives of that construction (they need jerk and snap,
//! hence the quintic), so a synthetic IMU sees a physically consistent flight.
//!
//! Times are `u64` nanoseconds on the outside; inside, seconds (`f64`) after the
//! trajectory's origin, so that absolute epoch times (TUM files: ~1.6e18 ns) lose no
//! precision in the polynomials.

use glam::{DMat3, DQuat, DVec3};

use super::spline::{self, Ends, Quintic};
use super::tum::TumSample;
use aeos_types::RigidTransform;

/// Standard gravity (m/s²); the world's gravity vector is `(0, 0, -GRAVITY)`.
pub const GRAVITY: f64 = 9.80665;

/// Spacing of the time knots of [`Trajectory::along_path`].
const PATH_KNOT_SPACING_S: f64 = 0.1;
/// Shortest start/stop ramp of [`Trajectory::along_path`].
const PATH_MIN_RAMP_S: f64 = 2.0;
/// Standard deviation of the Gaussian that smooths the heading of [`Trajectory::along_path`].
const PATH_YAW_SMOOTHING_S: f64 = 0.3;
/// Peak of the smootherstep speed profile's derivative: `max d/dx (6x⁵ - 15x⁴ + 10x³)`.
const SMOOTHERSTEP_PEAK_SLOPE: f64 = 1.875;

/// A timed waypoint: the body passes through `position` with yaw `yaw` at `time_ns`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    pub time_ns: u64,
    pub position: DVec3,
    /// ZYX yaw (rad). Consecutive yaws are unwrapped to the nearest turn, so the body turns
    /// the short way between waypoints.
    pub yaw: f64,
}

/// The body's kinematic state at an instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionState {
    /// `world_from_body`.
    pub pose: RigidTransform,
    /// Velocity in the world frame (m/s).
    pub velocity: DVec3,
    /// Acceleration in the world frame (m/s²), gravity not included.
    pub acceleration: DVec3,
    /// Angular velocity in the body frame (rad/s): `Ṙ = R [ω]×`.
    pub angular_velocity: DVec3,
    /// Angular acceleration in the body frame (rad/s²), the time derivative of
    /// `angular_velocity`.
    pub angular_acceleration: DVec3,
}

/// Why a trajectory could not be built.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    #[error("a trajectory needs at least {needed} waypoints, got {count}")]
    TooFewWaypoints { count: usize, needed: usize },
    #[error("waypoint {index}: {field} is not finite")]
    NonFinite { index: usize, field: &'static str },
    #[error(
        "waypoint {index}: time {time_ns} ns is not after the previous waypoint's {previous_ns} ns"
    )]
    NonIncreasingTime {
        index: usize,
        time_ns: u64,
        previous_ns: u64,
    },
    #[error("waypoint {index}: time {time_s} s is outside [0, 1.8e10) s")]
    TimeOutOfRange { index: usize, time_s: f64 },
    #[error("waypoint {index}: orientation quaternion has zero length")]
    ZeroQuaternion { index: usize },
    #[error("{name} = {value} must be finite and positive")]
    InvalidParameter { name: &'static str, value: f64 },
    #[error("the path has fewer than two distinct points")]
    DegeneratePath,
    #[error("window [{from_ns}, {to_ns}] ns is empty or outside the trajectory [{start_ns}, {end_ns}] ns")]
    Window {
        from_ns: u64,
        to_ns: u64,
        start_ns: u64,
        end_ns: u64,
    },
    #[error("the spline system is numerically singular (knot spacing too uneven)")]
    Singular,
}

/// One polynomial piece: position per axis and yaw, τ in seconds from the piece's start.
#[derive(Debug, Clone, Copy)]
struct Piece {
    pos: [Quintic; 3],
    yaw: Quintic,
}

/// A smooth, C4 body trajectory; see the module documentation.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// The instant that piece times are measured from (ns; may be before `start_ns`).
    origin_ns: i128,
    start_ns: u64,
    end_ns: u64,
    /// Start of each piece, seconds after `origin_ns`; strictly increasing.
    piece_start: Vec<f64>,
    pieces: Vec<Piece>,
    length_m: f64,
}

impl Trajectory {
    /// Through timed waypoints, at rest (zero velocity and acceleration) at the first and the
    /// last: position per axis and unwrapped yaw by quintic splines.
    pub fn from_waypoints(waypoints: &[Waypoint]) -> Result<Self, TrajectoryError> {
        if waypoints.len() < 2 {
            return Err(TrajectoryError::TooFewWaypoints {
                count: waypoints.len(),
                needed: 2,
            });
        }
        for (index, w) in waypoints.iter().enumerate() {
            if !w.position.is_finite() {
                return Err(TrajectoryError::NonFinite {
                    index,
                    field: "position",
                });
            }
            if !w.yaw.is_finite() {
                return Err(TrajectoryError::NonFinite {
                    index,
                    field: "yaw",
                });
            }
        }
        let times: Vec<u64> = waypoints.iter().map(|w| w.time_ns).collect();
        check_increasing(&times)?;
        let positions: Vec<DVec3> = waypoints.iter().map(|w| w.position).collect();
        let yaws = unwrap(waypoints.iter().map(|w| w.yaw));
        Self::build(&times, &positions, &yaws, Ends::Rest)
    }

    /// A polyline flown at constant `speed` (m/s) from rest to rest.
    ///
    /// The geometry is the natural quintic spline through the path's vertices, parametrised
    /// by chord length: it passes through every vertex and rounds corners between them
    /// (dense centre lines are followed closely; a coarse polyline with sharp corners bulges
    /// between its vertices). Along it, the speed rises from 0 to `speed` with a smootherstep
    /// profile over `max(2 s, 1.875 speed / max_accel)` so that the along-track acceleration
    /// never exceeds `max_accel`, cruises, and falls symmetrically to 0 at the last vertex (a
    /// path too short for both ramps is flown at a lower peak speed). Yaw follows the
    /// horizontal direction of travel, smoothed by a Gaussian of 0.3 s (a vertical stretch
    /// keeps the previous heading). Lateral acceleration is `speed² × curvature` and is not
    /// limited. The result is resampled every ~0.1 s into the quintic time spline.
    pub fn along_path(
        path: &[DVec3],
        speed: f64,
        max_accel: f64,
        start_time_ns: u64,
    ) -> Result<Self, TrajectoryError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(TrajectoryError::InvalidParameter {
                name: "speed",
                value: speed,
            });
        }
        if !(max_accel.is_finite() && max_accel > 0.0) {
            return Err(TrajectoryError::InvalidParameter {
                name: "max_accel",
                value: max_accel,
            });
        }
        if path.len() < 2 {
            return Err(TrajectoryError::TooFewWaypoints {
                count: path.len(),
                needed: 2,
            });
        }
        let mut points: Vec<DVec3> = Vec::with_capacity(path.len());
        for (index, &p) in path.iter().enumerate() {
            if !p.is_finite() {
                return Err(TrajectoryError::NonFinite {
                    index,
                    field: "position",
                });
            }
            if points.last().is_none_or(|&q| q.distance(p) > 1e-9) {
                points.push(p);
            }
        }
        if points.len() < 2 {
            return Err(TrajectoryError::DegeneratePath);
        }
        let curve = Curve::through(&points)?;
        let total = curve.length();

        // Time law: smootherstep ramps of duration `ramp`, cruise in between.
        let mut v = speed;
        let mut ramp = PATH_MIN_RAMP_S.max(SMOOTHERSTEP_PEAK_SLOPE * v / max_accel);
        if v * ramp > total {
            v = speed
                .min(total / PATH_MIN_RAMP_S)
                .min((total * max_accel / SMOOTHERSTEP_PEAK_SLOPE).sqrt());
            ramp = PATH_MIN_RAMP_S.max(SMOOTHERSTEP_PEAK_SLOPE * v / max_accel);
        }
        let cruise = ((total - v * ramp) / v).max(0.0);
        let duration = 2.0 * ramp + cruise;
        let ramp_distance = |x: f64| v * ramp * x.powi(4) * (x * x - 3.0 * x + 2.5);
        let distance_at = |t: f64| {
            if t <= ramp {
                ramp_distance(t / ramp)
            } else if t <= ramp + cruise {
                0.5 * v * ramp + v * (t - ramp)
            } else {
                total - ramp_distance(((duration - t) / ramp).max(0.0))
            }
        };

        let intervals = ((duration / PATH_KNOT_SPACING_S).ceil() as usize).max(1);
        let duration_ns = (duration * 1e9).round() as u64;
        let mut times = Vec::with_capacity(intervals + 1);
        let mut positions = Vec::with_capacity(intervals + 1);
        let mut headings: Vec<Option<f64>> = Vec::with_capacity(intervals + 1);
        for k in 0..=intervals {
            let dt_ns = (duration_ns as u128 * k as u128 / intervals as u128) as u64;
            let s = distance_at(dt_ns as f64 * 1e-9).clamp(0.0, total);
            let u = curve.parameter_at(s);
            let (p, tangent) = curve.point_and_tangent(u);
            times.push(start_time_ns + dt_ns);
            positions.push(p);
            let horizontal = tangent.truncate().length();
            headings
                .push((horizontal > 1e-6 * tangent.length()).then(|| tangent.y.atan2(tangent.x)));
        }
        // Undefined headings (vertical travel) take the previous one, or the next at the start.
        let first = headings.iter().flatten().next().copied().unwrap_or(0.0);
        let mut last = first;
        let raw: Vec<f64> = headings
            .iter()
            .map(|h| {
                if let Some(h) = h {
                    last = *h;
                }
                last
            })
            .collect();
        let yaw = gaussian_smooth(
            &unwrap(raw.into_iter()),
            PATH_YAW_SMOOTHING_S / (duration / intervals as f64),
        );
        Self::build(&times, &positions, &yaw, Ends::Rest)
    }

    /// From a TUM trajectory (e.g. logged ground truth), through every sample.
    ///
    /// Positions: the natural quintic spline (zero third and fourth derivatives at the
    /// ends) through the samples. Real logs are sampled unevenly (the CTU flights: 0.5 to
    /// 2 s, with gaps of up to 60 s where the drone hovered), and an interpolating spline
    /// swings far out in a long interval next to short ones. So every interval longer than
    /// twice the median sample interval first gets extra knots, at most that far apart, on
    /// a shape-preserving cubic (PCHIP: no overshoot per axis) through the samples; the
    /// spline then passes through the samples and the filled knots.
    ///
    /// Attitude: only the samples' ZYX yaw is kept (unwrapped, filled and splined the same
    /// way); roll and pitch come from the spline's acceleration like any other trajectory
    /// here. This is deliberate: a logged attitude carries estimation noise and vibration
    /// whose derivatives would dominate a synthetic gyro, and it is not consistent with the
    /// logged positions' acceleration, so a synthetic IMU built from it would not integrate
    /// back to the flight. The roll/pitch differ from the file's by the few degrees a real
    /// multirotor's attitude differs from the ideal thrust direction.
    ///
    /// For densely sampled, noisy data (motion capture at 100 Hz, SLAM output) an
    /// interpolating spline turns millimetre noise into large accelerations: use
    /// [`Trajectory::from_tum_smoothed`].
    pub fn from_tum(samples: &[TumSample]) -> Result<Self, TrajectoryError> {
        let (times, channels) = tum_channels(samples)?;
        let (times, channels) = fill_gaps(&times, &channels);
        Self::build_channels(&times, &channels, Ends::Natural)
    }

    /// Like [`Trajectory::from_tum`] but smoothed: positions and yaw by local linear
    /// regression with a Gaussian kernel of standard deviation `sigma_s` seconds, evaluated
    /// every `sigma_s / 2` and splined. It no longer passes through the samples (the bias
    /// is about `acceleration · sigma² / 2`), and filters noise above about
    /// `1 / (2π sigma)` Hz.
    pub fn from_tum_smoothed(samples: &[TumSample], sigma_s: f64) -> Result<Self, TrajectoryError> {
        if !(sigma_s.is_finite() && sigma_s > 0.0) {
            return Err(TrajectoryError::InvalidParameter {
                name: "sigma_s",
                value: sigma_s,
            });
        }
        let (times, channels) = tum_channels(samples)?;
        let (times, channels) = fill_gaps(&times, &channels);
        let (times, channels) = smooth_on_grid(&times, &channels, sigma_s);
        Self::build_channels(&times, &channels, Ends::Natural)
    }

    fn build_channels(
        times: &[u64],
        channels: &[[f64; 4]],
        ends: Ends,
    ) -> Result<Self, TrajectoryError> {
        let positions: Vec<DVec3> = channels
            .iter()
            .map(|c| DVec3::new(c[0], c[1], c[2]))
            .collect();
        let yaws: Vec<f64> = channels.iter().map(|c| c[3]).collect();
        Self::build(times, &positions, &yaws, ends)
    }

    fn build(
        times: &[u64],
        positions: &[DVec3],
        yaws: &[f64],
        ends: Ends,
    ) -> Result<Self, TrajectoryError> {
        let origin = times[0];
        let t: Vec<f64> = times.iter().map(|&x| (x - origin) as f64 * 1e-9).collect();
        let axis = |k: usize| -> Result<Vec<Quintic>, TrajectoryError> {
            let y: Vec<f64> = positions.iter().map(|p| p[k]).collect();
            spline::quintic_spline(&t, &y, ends).ok_or(TrajectoryError::Singular)
        };
        let (x, y, z) = (axis(0)?, axis(1)?, axis(2)?);
        let yaw = spline::quintic_spline(&t, yaws, ends).ok_or(TrajectoryError::Singular)?;
        let pieces = (0..t.len() - 1)
            .map(|i| Piece {
                pos: [x[i], y[i], z[i]],
                yaw: yaw[i],
            })
            .collect();
        let mut out = Self {
            origin_ns: origin as i128,
            start_ns: times[0],
            end_ns: *times.last().unwrap(),
            piece_start: t[..t.len() - 1].to_vec(),
            pieces,
            length_m: 0.0,
        };
        out.length_m = out.arc_length(out.start_ns, out.end_ns);
        Ok(out)
    }

    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    pub fn end_ns(&self) -> u64 {
        self.end_ns
    }

    pub fn duration_s(&self) -> f64 {
        (self.end_ns - self.start_ns) as f64 * 1e-9
    }

    /// Path length (m) between start and end.
    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    /// The piece holding `t_ns` (clamped to [start, end]) and the time into it (s).
    #[inline]
    fn locate(&self, t_ns: u64) -> (usize, f64) {
        let t_ns = t_ns.clamp(self.start_ns, self.end_ns);
        let t = (t_ns as i128 - self.origin_ns) as f64 * 1e-9;
        let i = self
            .piece_start
            .partition_point(|&s| s <= t)
            .saturating_sub(1);
        (i, t - self.piece_start[i])
    }

    /// The full kinematic state at `t_ns`, clamped to [start, end] (outside, the state at
    /// the nearer end, with that end's velocity).
    pub fn state_at(&self, t_ns: u64) -> MotionState {
        let (i, tau) = self.locate(t_ns);
        let piece = &self.pieces[i];
        let [x, y, z] = piece.pos.map(|c| spline::eval4(&c, tau));
        let d = |k: usize| DVec3::new(x[k], y[k], z[k]);
        let yaw = spline::eval2(&piece.yaw, tau);
        let att = attitude(d(2), d(3), d(4), yaw);
        MotionState {
            pose: RigidTransform::new(att.rotation, d(0)),
            velocity: d(1),
            acceleration: d(2),
            angular_velocity: att.angular_velocity,
            angular_acceleration: att.angular_acceleration,
        }
    }

    /// `world_from_body` at `t_ns` (clamped), equal to `state_at(t_ns).pose` but without
    /// the derivatives: one binary search over the pieces and no allocation.
    #[inline]
    pub fn pose_at(&self, t_ns: u64) -> RigidTransform {
        let (i, tau) = self.locate(t_ns);
        let piece = &self.pieces[i];
        let (px, ax) = spline::eval_value_and_second(&piece.pos[0], tau);
        let (py, ay) = spline::eval_value_and_second(&piece.pos[1], tau);
        let (pz, az) = spline::eval_value_and_second(&piece.pos[2], tau);
        let yaw = spline::eval_value_and_second(&piece.yaw, tau).0;
        RigidTransform::new(
            rotation_from(DVec3::new(ax, ay, az), yaw),
            DVec3::new(px, py, pz),
        )
    }

    /// The same trajectory restricted to `[from_ns, to_ns]`, on the same clock (times are
    /// not shifted; see [`Trajectory::starting_at`] for that). For 60 s training episodes
    /// cut from a long flight. The window is not brought to rest: its ends keep the
    /// flight's velocity, and queries outside it clamp to them.
    pub fn window(&self, from_ns: u64, to_ns: u64) -> Result<Self, TrajectoryError> {
        if !(self.start_ns <= from_ns && from_ns < to_ns && to_ns <= self.end_ns) {
            return Err(TrajectoryError::Window {
                from_ns,
                to_ns,
                start_ns: self.start_ns,
                end_ns: self.end_ns,
            });
        }
        let first = self.locate(from_ns).0;
        let t_to = (to_ns as i128 - self.origin_ns) as f64 * 1e-9;
        // The last piece starting strictly before `to_ns` (or the first).
        let last = self
            .piece_start
            .partition_point(|&s| s < t_to)
            .saturating_sub(1)
            .max(first);
        let mut out = Self {
            origin_ns: self.origin_ns,
            start_ns: from_ns,
            end_ns: to_ns,
            piece_start: self.piece_start[first..=last].to_vec(),
            pieces: self.pieces[first..=last].to_vec(),
            length_m: 0.0,
        };
        out.length_m = out.arc_length(from_ns, to_ns);
        Ok(out)
    }

    /// The same trajectory shifted in time so that it starts at `start_ns` (e.g. an episode
    /// clock starting at 0).
    pub fn starting_at(&self, start_ns: u64) -> Self {
        let shift = start_ns as i128 - self.start_ns as i128;
        Self {
            origin_ns: self.origin_ns + shift,
            start_ns,
            end_ns: (self.end_ns as i128 + shift) as u64,
            ..self.clone()
        }
    }

    /// Arc length between two instants by Gauss-Legendre quadrature of the speed.
    fn arc_length(&self, from_ns: u64, to_ns: u64) -> f64 {
        // 5-point Gauss-Legendre nodes and weights on [-1, 1].
        const NODES: [f64; 5] = [
            0.0,
            -0.538_469_310_105_683_1,
            0.538_469_310_105_683_1,
            -0.906_179_845_938_664,
            0.906_179_845_938_664,
        ];
        const WEIGHTS: [f64; 5] = [
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
            0.236_926_885_056_189_1,
        ];
        const SUBINTERVALS: usize = 8;
        let rel = |t: u64| (t as i128 - self.origin_ns) as f64 * 1e-9;
        let (a, b) = (rel(from_ns), rel(to_ns));
        let mut total = 0.0;
        for (i, piece) in self.pieces.iter().enumerate() {
            let s0 = self.piece_start[i];
            let s1 = self
                .piece_start
                .get(i + 1)
                .copied()
                .unwrap_or(f64::INFINITY);
            let (lo, hi) = (a.max(s0), b.min(s1));
            if hi <= lo {
                continue;
            }
            let step = (hi - lo) / SUBINTERVALS as f64;
            for k in 0..SUBINTERVALS {
                let mid = lo + (k as f64 + 0.5) * step - s0;
                for (x, w) in NODES.iter().zip(WEIGHTS) {
                    let tau = mid + 0.5 * step * x;
                    let v = DVec3::new(
                        spline::eval2(&piece.pos[0], tau)[1],
                        spline::eval2(&piece.pos[1], tau)[1],
                        spline::eval2(&piece.pos[2], tau)[1],
                    );
                    total += 0.5 * step * w * v.length();
                }
            }
        }
        total
    }
}

/// Validated TUM samples as times (ns) and channels `[x, y, z, unwrapped yaw]`.
fn tum_channels(samples: &[TumSample]) -> Result<(Vec<u64>, Vec<[f64; 4]>), TrajectoryError> {
    if samples.len() < 2 {
        return Err(TrajectoryError::TooFewWaypoints {
            count: samples.len(),
            needed: 2,
        });
    }
    let mut times = Vec::with_capacity(samples.len());
    for (index, s) in samples.iter().enumerate() {
        if !s.time_s.is_finite() {
            return Err(TrajectoryError::NonFinite {
                index,
                field: "time",
            });
        }
        if !(0.0..1.8e10).contains(&s.time_s) {
            return Err(TrajectoryError::TimeOutOfRange {
                index,
                time_s: s.time_s,
            });
        }
        if !s.position.is_finite() {
            return Err(TrajectoryError::NonFinite {
                index,
                field: "position",
            });
        }
        if !s.orientation.is_finite() {
            return Err(TrajectoryError::NonFinite {
                index,
                field: "orientation",
            });
        }
        if s.orientation.length() < 1e-9 {
            return Err(TrajectoryError::ZeroQuaternion { index });
        }
        times.push((s.time_s * 1e9).round() as u64);
    }
    check_increasing(&times)?;
    let yaws = unwrap(samples.iter().map(|s| yaw_of(s.orientation.normalize())));
    let channels = samples
        .iter()
        .zip(yaws)
        .map(|(s, yaw)| [s.position.x, s.position.y, s.position.z, yaw])
        .collect();
    Ok((times, channels))
}

/// PCHIP (Fritsch-Carlson) slopes of one channel: a shape-preserving cubic Hermite
/// interpolant, no overshoot between samples.
fn pchip_slopes(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len();
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    if n == 2 {
        return vec![delta[0]; 2];
    }
    let mut d = vec![0.0; n];
    for i in 1..n - 1 {
        let (a, b) = (delta[i - 1], delta[i]);
        if a * b > 0.0 {
            let w1 = 2.0 * h[i] + h[i - 1];
            let w2 = h[i] + 2.0 * h[i - 1];
            d[i] = (w1 + w2) / (w1 / a + w2 / b);
        }
    }
    let edge = |h0: f64, h1: f64, d0: f64, d1: f64| {
        let d = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
        if d * d0 <= 0.0 {
            0.0
        } else if d0 * d1 <= 0.0 && d.abs() > 3.0 * d0.abs() {
            3.0 * d0
        } else {
            d
        }
    };
    d[0] = edge(h[0], h[1], delta[0], delta[1]);
    d[n - 1] = edge(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
    d
}

/// Inserts knots into every interval longer than twice the median interval, at most that
/// far apart, on the PCHIP interpolant of each channel.
fn fill_gaps(times: &[u64], channels: &[[f64; 4]]) -> (Vec<u64>, Vec<[f64; 4]>) {
    let mut intervals: Vec<u64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    intervals.sort_unstable();
    let max_gap = 2 * intervals[intervals.len() / 2];
    if intervals.last().is_none_or(|&g| g <= max_gap) {
        return (times.to_vec(), channels.to_vec());
    }
    let t: Vec<f64> = times
        .iter()
        .map(|&x| (x - times[0]) as f64 * 1e-9)
        .collect();
    let slopes: Vec<Vec<f64>> = (0..4)
        .map(|k| {
            let y: Vec<f64> = channels.iter().map(|c| c[k]).collect();
            pchip_slopes(&t, &y)
        })
        .collect();
    let mut out_t = Vec::with_capacity(times.len());
    let mut out_c = Vec::with_capacity(times.len());
    for i in 0..times.len() {
        out_t.push(times[i]);
        out_c.push(channels[i]);
        if i + 1 == times.len() {
            break;
        }
        let gap = times[i + 1] - times[i];
        if gap <= max_gap {
            continue;
        }
        let pieces = gap.div_ceil(max_gap);
        let h = t[i + 1] - t[i];
        for j in 1..pieces {
            let offset = gap * j / pieces;
            let s = (offset as f64 * 1e-9) / h;
            // Cubic Hermite basis.
            let (h00, h10) = ((1.0 + 2.0 * s) * (1.0 - s).powi(2), s * (1.0 - s).powi(2));
            let (h01, h11) = (s * s * (3.0 - 2.0 * s), s * s * (s - 1.0));
            let mut c = [0.0; 4];
            for (k, ck) in c.iter_mut().enumerate() {
                *ck = h00 * channels[i][k]
                    + h10 * h * slopes[k][i]
                    + h01 * channels[i + 1][k]
                    + h11 * h * slopes[k][i + 1];
            }
            out_t.push(times[i] + offset);
            out_c.push(c);
        }
    }
    (out_t, out_c)
}

/// Local linear regression with a Gaussian kernel, evaluated on a grid of spacing
/// `sigma / 2` from the first to the last sample (both kept as grid ends).
fn smooth_on_grid(times: &[u64], channels: &[[f64; 4]], sigma: f64) -> (Vec<u64>, Vec<[f64; 4]>) {
    let t: Vec<f64> = times
        .iter()
        .map(|&x| (x - times[0]) as f64 * 1e-9)
        .collect();
    let duration = *t.last().unwrap();
    let steps = ((duration / (0.5 * sigma)).ceil() as usize).max(1);
    let total_ns = times[times.len() - 1] - times[0];
    let mut out_t = Vec::with_capacity(steps + 1);
    let mut out_c = Vec::with_capacity(steps + 1);
    let mut lo = 0;
    for k in 0..=steps {
        let offset = (total_ns as u128 * k as u128 / steps as u128) as u64;
        let g = offset as f64 * 1e-9;
        while lo < t.len() && t[lo] < g - 3.0 * sigma {
            lo += 1;
        }
        // Weighted sums for y ≈ α + β (t - g).
        let (mut s0, mut s1, mut s2) = (0.0, 0.0, 0.0);
        let (mut r0, mut r1) = ([0.0; 4], [0.0; 4]);
        for j in lo..t.len() {
            let d = t[j] - g;
            if d > 3.0 * sigma {
                break;
            }
            let w = (-0.5 * (d / sigma).powi(2)).exp();
            s0 += w;
            s1 += w * d;
            s2 += w * d * d;
            for m in 0..4 {
                r0[m] += w * channels[j][m];
                r1[m] += w * d * channels[j][m];
            }
        }
        let det = s0 * s2 - s1 * s1;
        let mut c = [0.0; 4];
        if s0 < 1e-12 {
            // No sample within 3σ (σ far below the sample spacing): linear interpolation.
            let j = t.partition_point(|&x| x <= g).clamp(1, t.len() - 1);
            let f = ((g - t[j - 1]) / (t[j] - t[j - 1])).clamp(0.0, 1.0);
            for m in 0..4 {
                c[m] = channels[j - 1][m] + f * (channels[j][m] - channels[j - 1][m]);
            }
            out_t.push(times[0] + offset);
            out_c.push(c);
            continue;
        }
        for m in 0..4 {
            c[m] = if det > 1e-12 * s0 * s0 * sigma * sigma {
                (s2 * r0[m] - s1 * r1[m]) / det
            } else {
                r0[m] / s0
            };
        }
        out_t.push(times[0] + offset);
        out_c.push(c);
    }
    (out_t, out_c)
}

fn check_increasing(times: &[u64]) -> Result<(), TrajectoryError> {
    for (index, w) in times.windows(2).enumerate() {
        if w[1] <= w[0] {
            return Err(TrajectoryError::NonIncreasingTime {
                index: index + 1,
                time_ns: w[1],
                previous_ns: w[0],
            });
        }
    }
    Ok(())
}

/// Unwraps angles so that consecutive ones differ by at most π.
fn unwrap(angles: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for a in angles {
        let next = match out.last() {
            None => a,
            Some(&prev) => prev + wrap_pi(a - prev),
        };
        out.push(next);
    }
    out
}

/// The angle in (-π, π].
pub(crate) fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = a.rem_euclid(TAU);
    if w > PI {
        w - TAU
    } else {
        w
    }
}

/// Gaussian smoothing with standard deviation `sigma` samples, truncated at 3σ and
/// renormalised at the ends.
fn gaussian_smooth(x: &[f64], sigma: f64) -> Vec<f64> {
    if sigma < 0.5 {
        return x.to_vec();
    }
    let half = (3.0 * sigma).ceil() as usize;
    let kernel: Vec<f64> = (0..=half)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    (0..x.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half).min(x.len() - 1);
            let (mut s, mut w) = (0.0, 0.0);
            for (j, &xj) in x.iter().enumerate().take(hi + 1).skip(lo) {
                let k = kernel[i.abs_diff(j)];
                s += k * xj;
                w += k;
            }
            s / w
        })
        .collect()
}

/// The ZYX (yaw-pitch-roll) yaw of a rotation: the heading of its x axis.
pub(crate) fn yaw_of(q: DQuat) -> f64 {
    let x = q * DVec3::X;
    x.y.atan2(x.x)
}

/// The thrust direction (body z): `a + g ẑ`, or world z if that vanishes (free fall).
#[inline]
fn thrust(a: DVec3) -> DVec3 {
    a + DVec3::new(0.0, 0.0, GRAVITY)
}

/// The multirotor attitude for world acceleration `a` and ZYX yaw `yaw`.
#[inline]
fn rotation_from(a: DVec3, yaw: f64) -> DQuat {
    let t = thrust(a);
    let z = t.try_normalize().unwrap_or(DVec3::Z);
    let (s, c) = yaw.sin_cos();
    let yc = DVec3::new(-s, c, 0.0);
    let x = yc
        .cross(z)
        .try_normalize()
        .unwrap_or_else(|| DVec3::new(c, s, 0.0));
    let y = z.cross(x);
    DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize()
}

/// `n = u / |u|` with its first two time derivatives.
#[inline]
fn normalize_d2(u: DVec3, du: DVec3, ddu: DVec3) -> (DVec3, DVec3, DVec3) {
    let s = u.length();
    let n = u / s;
    let sd = n.dot(du);
    let dn = (du - n * sd) / s;
    let sdd = dn.dot(du) + n.dot(ddu);
    let ddn = (ddu - 2.0 * sd * dn - sdd * n) / s;
    (n, dn, ddn)
}

struct Attitude {
    rotation: DQuat,
    angular_velocity: DVec3,
    angular_acceleration: DVec3,
}

/// Attitude and its body-frame angular velocity and acceleration from acceleration, jerk,
/// snap and yaw `[ψ, ψ̇, ψ̈]`. With `R = [x y z]`: `ω = (-y·ż, x·ż, y·ẋ)` and `α = ω̇`.
fn attitude(a: DVec3, jerk: DVec3, snap: DVec3, yaw: [f64; 3]) -> Attitude {
    let rotation = rotation_from(a, yaw[0]);
    let t = thrust(a);
    let (s, c) = yaw[0].sin_cos();
    let yc = DVec3::new(-s, c, 0.0);
    if t.length() < 1e-9 || yc.cross(t.normalize()).length() < 1e-9 {
        // Free fall or thrust along the heading's normal: the construction is singular;
        // report no rotation rate rather than NaN.
        return Attitude {
            rotation,
            angular_velocity: DVec3::ZERO,
            angular_acceleration: DVec3::ZERO,
        };
    }
    let (z, dz, ddz) = normalize_d2(t, jerk, snap);
    let dir = DVec3::new(-c, -s, 0.0);
    let dyc = yaw[1] * dir;
    let ddyc = yaw[2] * dir + yaw[1] * yaw[1] * DVec3::new(s, -c, 0.0);
    let w = yc.cross(z);
    let dw = dyc.cross(z) + yc.cross(dz);
    let ddw = ddyc.cross(z) + 2.0 * dyc.cross(dz) + yc.cross(ddz);
    let (x, dx, ddx) = normalize_d2(w, dw, ddw);
    let y = z.cross(x);
    let dy = dz.cross(x) + z.cross(dx);
    let angular_velocity = DVec3::new(-y.dot(dz), x.dot(dz), y.dot(dx));
    let angular_acceleration = DVec3::new(
        -(dy.dot(dz) + y.dot(ddz)),
        dx.dot(dz) + x.dot(ddz),
        dy.dot(dx) + y.dot(ddx),
    );
    Attitude {
        rotation,
        angular_velocity,
        angular_acceleration,
    }
}

/// A smooth geometric curve through points, parametrised by cumulative chord length `u`,
/// with an arc-length table to invert `s -> u`.
struct Curve {
    knots: Vec<f64>,
    axes: [Vec<Quintic>; 3],
    /// `(u, s)` pairs, dense enough for linear interpolation plus one Newton step.
    table: Vec<(f64, f64)>,
}

impl Curve {
    fn through(points: &[DVec3]) -> Result<Self, TrajectoryError> {
        let mut knots = Vec::with_capacity(points.len());
        let mut u = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                u += p.distance(points[i - 1]);
            }
            knots.push(u);
        }
        let axis = |k: usize| -> Result<Vec<Quintic>, TrajectoryError> {
            let y: Vec<f64> = points.iter().map(|p| p[k]).collect();
            spline::quintic_spline(&knots, &y, Ends::Natural).ok_or(TrajectoryError::Singular)
        };
        let axes = [axis(0)?, axis(1)?, axis(2)?];
        let mut curve = Self {
            knots,
            axes,
            table: Vec::new(),
        };
        let mut table = vec![(0.0, 0.0)];
        let mut s = 0.0;
        for i in 0..curve.knots.len() - 1 {
            let (u0, u1) = (curve.knots[i], curve.knots[i + 1]);
            let steps = ((u1 - u0) / 0.05).ceil().max(8.0) as usize;
            for k in 0..steps {
                let a = u0 + (u1 - u0) * k as f64 / steps as f64;
                let b = u0 + (u1 - u0) * (k + 1) as f64 / steps as f64;
                s += curve.arc(a, b);
                table.push((b, s));
            }
        }
        curve.table = table;
        Ok(curve)
    }

    fn length(&self) -> f64 {
        self.table.last().map_or(0.0, |e| e.1)
    }

    fn piece(&self, u: f64) -> (usize, f64) {
        let i = self
            .knots
            .partition_point(|&k| k <= u)
            .saturating_sub(1)
            .min(self.knots.len() - 2);
        (i, u - self.knots[i])
    }

    fn point_and_tangent(&self, u: f64) -> (DVec3, DVec3) {
        let (i, tau) = self.piece(u);
        let [x, y, z] = [0, 1, 2].map(|k| spline::eval2(&self.axes[k][i], tau));
        (DVec3::new(x[0], y[0], z[0]), DVec3::new(x[1], y[1], z[1]))
    }

    /// Arc length between `a` and `b` (close together) by 3-point Gauss-Legendre.
    fn arc(&self, a: f64, b: f64) -> f64 {
        const X: f64 = 0.774_596_669_241_483_4;
        let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
        let speed = |u: f64| self.point_and_tangent(u).1.length();
        h * (5.0 / 9.0 * (speed(m - h * X) + speed(m + h * X)) + 8.0 / 9.0 * speed(m))
    }

    /// The parameter at arc length `s`.
    fn parameter_at(&self, s: f64) -> f64 {
        let j = self
            .table
            .partition_point(|e| e.1 <= s)
            .clamp(1, self.table.len() - 1);
        let (u0, s0) = self.table[j - 1];
        let (u1, s1) = self.table[j];
        let mut u = if s1 > s0 {
            u0 + (u1 - u0) * (s - s0) / (s1 - s0)
        } else {
            u0
        };
        let speed = self.point_and_tangent(u).1.length();
        if speed > 1e-9 {
            u -= (s0 + self.arc(u0, u) - s) / speed;
        }
        u.clamp(u0, u1)
    }
}
