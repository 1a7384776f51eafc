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
//!
//! The jobs are split by file: this one holds the trajectory type and its queries;
//! [`flatness`] the attitude a multirotor flies for an acceleration and yaw, [`path`] the
//! constant-speed flight along a polyline ([`Trajectory::along_path`]), [`tum_fit`] the fit
//! through TUM samples ([`Trajectory::from_tum`]), [`angle`] the yaw helpers.

use glam::DVec3;

use crate::motion::spline::{self, Ends, Quintic};
use aeos_types::RigidTransform;

mod angle;
mod flatness;
mod path;
mod tum_fit;

use angle::unwrap;
use flatness::{attitude, rotation_from};

// The in-crate tests' path to the angle helpers.
#[cfg(test)]
pub(crate) use angle::{wrap_pi, yaw_of};

/// Standard gravity (m/s²); the world's gravity vector is `(0, 0, -GRAVITY)`.
pub const GRAVITY: f64 = 9.80665;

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
            end_ns: times[times.len() - 1],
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
