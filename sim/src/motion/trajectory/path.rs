//! A polyline flown at constant speed: [`Trajectory::along_path`], the chord-length curve
//! through the path's vertices and its arc-length table, and the heading's smoothing.

use glam::DVec3;

use super::angle::unwrap;
use super::{Trajectory, TrajectoryError};
use crate::motion::spline::{self, Ends, Quintic};

/// Spacing of the time knots of [`Trajectory::along_path`].
const PATH_KNOT_SPACING_S: f64 = 0.1;
/// Shortest start/stop ramp of [`Trajectory::along_path`].
const PATH_MIN_RAMP_S: f64 = 2.0;
/// Standard deviation of the Gaussian that smooths the heading of [`Trajectory::along_path`].
const PATH_YAW_SMOOTHING_S: f64 = 0.3;
/// Peak of the smootherstep speed profile's derivative: `max d/dx (6x⁵ - 15x⁴ + 10x³)`.
const SMOOTHERSTEP_PEAK_SLOPE: f64 = 1.875;

impl Trajectory {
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
