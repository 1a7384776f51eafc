//! Human-like flights along a path: a pilot changes speed every few seconds, stops now and
//! then to hover, and looks around while flying, instead of cruising along the centre line
//! at one speed with the nose on the path. The mean speed over the flight is the one asked
//! for, so a scene keeps the paper's length and duration.

use std::f64::consts::TAU;

use glam::DVec3;

use super::profile::along;
use super::{Trajectory, TrajectoryError, Waypoint};
use crate::SimRng;

/// How the pilot flies. Defaults: a new speed every 6-15 s between 0.5x and 1.5x the
/// cruise, a 2-5 s hover in 15 % of those changes, accelerations up to 1 m/s², and the nose
/// swinging up to ±40° from the direction of travel (two slow sines).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotStyle {
    pub segment_s: (f64, f64),
    pub speed_factor: (f64, f64),
    pub stop_probability: f64,
    pub stop_s: (f64, f64),
    pub max_accel: f64,
    pub look_around_rad: f64,
}

impl Default for PilotStyle {
    fn default() -> Self {
        Self {
            segment_s: (6.0, 15.0),
            speed_factor: (0.5, 1.5),
            stop_probability: 0.15,
            stop_s: (2.0, 5.0),
            max_accel: 1.0,
            look_around_rad: 40f64.to_radians(),
        }
    }
}

const STEP_S: f64 = 0.1;

/// Flies `path` from rest to rest at a mean speed of `mean_speed` (m/s), the pilot's
/// choices drawn from `seed`. Waypoints every 0.5 s.
pub fn human_like(
    path: &[DVec3],
    mean_speed: f64,
    style: &PilotStyle,
    seed: u64,
    start_ns: u64,
) -> Result<Trajectory, TrajectoryError> {
    if !(mean_speed.is_finite() && mean_speed > 0.0) {
        return Err(TrajectoryError::InvalidParameter {
            name: "mean_speed",
            value: mean_speed,
        });
    }
    let lengths: Vec<f64> = std::iter::once(0.0)
        .chain(path.windows(2).scan(0.0, |s, w| {
            *s += (w[1] - w[0]).length();
            Some(*s)
        }))
        .collect();
    let total = lengths.last().copied().unwrap_or(0.0);
    if path.len() < 2 || total <= 0.0 {
        return Err(TrajectoryError::DegeneratePath);
    }
    let wanted_s = total / mean_speed;
    let targets = speed_targets(style, seed, 3.0 * wanted_s + 60.0);
    // The stops and ramps slow the flight; scale the cruise until the duration is right.
    let mut cruise = mean_speed;
    let mut distances = integrate(&targets, cruise, style.max_accel, total);
    for _ in 0..4 {
        let flown_s = distances.len() as f64 * STEP_S;
        cruise *= flown_s / wanted_s;
        distances = integrate(&targets, cruise, style.max_accel, total);
    }
    let mut rng = SimRng::new(seed).fork(7);
    let waves: [(f64, f64, f64); 2] = [
        (0.6, rng.range(8.0, 20.0), rng.range(0.0, TAU)),
        (0.4, rng.range(5.0, 12.0), rng.range(0.0, TAU)),
    ];
    let every = (0.5 / STEP_S).round() as usize;
    let mut waypoints = Vec::with_capacity(distances.len() / every + 2);
    for (k, &s) in distances.iter().enumerate() {
        if k % every != 0 && k + 1 != distances.len() {
            continue;
        }
        let t = k as f64 * STEP_S;
        let (position, heading) = along(path, &lengths, s);
        let look: f64 = waves
            .iter()
            .map(|&(weight, period, phase)| weight * (TAU * t / period + phase).sin())
            .sum();
        waypoints.push(Waypoint {
            time_ns: start_ns + (t * 1e9).round() as u64,
            position,
            yaw: heading + style.look_around_rad * look,
        });
    }
    Trajectory::from_waypoints(&waypoints)
}

/// The pilot's target speed factor every `STEP_S` for `seconds`: piecewise constant.
fn speed_targets(style: &PilotStyle, seed: u64, seconds: f64) -> Vec<f64> {
    let mut rng = SimRng::new(seed).fork(6);
    let steps = (seconds / STEP_S).ceil() as usize;
    let mut targets = Vec::with_capacity(steps);
    while targets.len() < steps {
        let (factor, duration) = if rng.uniform() < style.stop_probability {
            (0.0, rng.range(style.stop_s.0, style.stop_s.1))
        } else {
            (
                rng.range(style.speed_factor.0, style.speed_factor.1),
                rng.range(style.segment_s.0, style.segment_s.1),
            )
        };
        let n = (duration / STEP_S).round().max(1.0) as usize;
        targets.extend(std::iter::repeat_n(factor, n));
    }
    targets.truncate(steps);
    targets
}

/// Distance along the path every `STEP_S` until `total`: the speed follows `cruise` times
/// the targets within `max_accel`, and brakes in time to stop at the end.
fn integrate(targets: &[f64], cruise: f64, max_accel: f64, total: f64) -> Vec<f64> {
    let mut distances = vec![0.0];
    let (mut s, mut v) = (0.0f64, 0.0f64);
    for &target in targets.iter().cycle() {
        let remaining = (total - s).max(0.0);
        let braking = (2.0 * max_accel * remaining).sqrt();
        // Never stop for good before the end: a hover ends when the next target comes.
        let wanted = (cruise * target).min(braking);
        let dv = (wanted - v).clamp(-max_accel * STEP_S, max_accel * STEP_S);
        let next = (v + dv).max(0.0);
        s += 0.5 * (v + next) * STEP_S;
        v = next;
        if s >= total || (remaining < 1e-3 && v < 1e-3) {
            distances.push(total);
            break;
        }
        distances.push(s);
        // 11 days of flight: a bound, so that no setting can loop for ever.
        if distances.len() > 10_000_000 {
            break;
        }
    }
    distances
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(length: f64) -> Vec<DVec3> {
        (0..=100)
            .map(|k| DVec3::new(length * k as f64 / 100.0, 0.0, 2.0))
            .collect()
    }

    #[test]
    fn the_flight_keeps_the_mean_speed_and_varies_it() {
        let path = straight(600.0);
        let t = human_like(&path, 2.4, &PilotStyle::default(), 3, 0).unwrap();
        let mean = t.length_m() / t.duration_s();
        assert!((mean / 2.4 - 1.0).abs() < 0.03, "mean speed {mean}");
        let speeds: Vec<f64> = (0..(t.duration_s() as u64 * 10))
            .map(|k| t.state_at(k * 100_000_000).velocity.length())
            .collect();
        let max = speeds.iter().copied().fold(0.0, f64::max);
        let hovering = speeds.iter().filter(|&&v| v < 0.05).count();
        assert!(max > 1.3 * 2.4, "top speed {max}");
        assert!(hovering > 20, "{hovering} samples hovering");
    }

    #[test]
    fn the_nose_looks_around_the_direction_of_travel() {
        let path = straight(300.0);
        let t = human_like(&path, 2.0, &PilotStyle::default(), 5, 0).unwrap();
        let yaws: Vec<f64> = (0..(t.duration_s() as u64 * 10))
            .map(|k| {
                let q = t.pose_at(k * 100_000_000).rotation;
                (q * DVec3::X).y.atan2((q * DVec3::X).x)
            })
            .collect();
        let max = yaws.iter().map(|y| y.abs()).fold(0.0, f64::max);
        assert!(
            max > 20f64.to_radians() && max < 45f64.to_radians(),
            "{max}"
        );
    }

    #[test]
    fn the_same_seed_flies_the_same_flight() {
        let path = straight(100.0);
        let a = human_like(&path, 2.0, &PilotStyle::default(), 9, 0).unwrap();
        let b = human_like(&path, 2.0, &PilotStyle::default(), 9, 0).unwrap();
        assert_eq!(a.end_ns(), b.end_ns());
        assert_eq!(a.pose_at(17_300_000_000), b.pose_at(17_300_000_000));
    }
}
