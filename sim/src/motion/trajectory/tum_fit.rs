//! Fitting a trajectory through TUM samples: validation, gap filling on a shape-preserving
//! cubic (PCHIP), and optional Gaussian local-linear smoothing.

use super::angle::{unwrap, yaw_of};
use super::{check_increasing, Trajectory, TrajectoryError};
use crate::motion::spline::Ends;
use crate::motion::tum::TumSample;
use glam::DVec3;

impl Trajectory {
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
    let duration = t[t.len() - 1];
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
