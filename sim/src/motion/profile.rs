//! Real flights as motion profiles: a logged drone's speed over time, flown along another
//! path.

use glam::DVec3;

use super::{Trajectory, TrajectoryError, Waypoint};

/// Flies `path` with the speed over time of `source` (a logged flight): the distance
/// travelled along the path after t seconds equals the logged flight's, so hovering,
/// accelerations and slow passages keep their timing. Heading follows the path. The flight
/// ends where the path or the log ends, whichever comes first. Waypoints every `step_s`.
pub fn follow_speed_profile(
    source: &Trajectory,
    path: &[DVec3],
    start_ns: u64,
    step_s: f64,
) -> Result<Trajectory, TrajectoryError> {
    let lengths: Vec<f64> = std::iter::once(0.0)
        .chain(path.windows(2).scan(0.0, |s, w| {
            *s += (w[1] - w[0]).length();
            Some(*s)
        }))
        .collect();
    let total = lengths.last().copied().unwrap_or(0.0);
    let step_ns = (step_s * 1e9) as u64;
    let mut waypoints = Vec::new();
    let mut travelled = 0.0;
    let mut t = source.start_ns();
    let mut previous_speed = source.state_at(t).velocity.length();
    while t <= source.end_ns() && travelled <= total {
        let (position, heading) = along(path, &lengths, travelled);
        waypoints.push(Waypoint {
            time_ns: start_ns + (t - source.start_ns()),
            position,
            yaw: heading,
        });
        let speed = source.state_at(t + step_ns).velocity.length();
        travelled += 0.5 * (previous_speed + speed) * step_s;
        previous_speed = speed;
        t += step_ns;
    }
    Trajectory::from_waypoints(&waypoints)
}

/// The point `s` metres along the polyline, and the heading of its segment.
pub(super) fn along(path: &[DVec3], lengths: &[f64], s: f64) -> (DVec3, f64) {
    let i = lengths
        .partition_point(|&l| l <= s)
        .clamp(1, path.len().max(2) - 1);
    let (a, b) = (path[i - 1], path[i]);
    let segment = (lengths[i] - lengths[i - 1]).max(1e-12);
    let f = ((s - lengths[i - 1]) / segment).clamp(0.0, 1.0);
    let d = b - a;
    (a + d * f, d.y.atan2(d.x))
}
