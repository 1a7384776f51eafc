//! Angles: wrapping, unwrapping, and the yaw of a rotation.

use glam::{DQuat, DVec3};

/// Unwraps angles so that consecutive ones differ by at most π.
pub(super) fn unwrap(angles: impl Iterator<Item = f64>) -> Vec<f64> {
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

/// The ZYX (yaw-pitch-roll) yaw of a rotation: the heading of its x axis.
pub(crate) fn yaw_of(q: DQuat) -> f64 {
    let x = q * DVec3::X;
    x.y.atan2(x.x)
}
