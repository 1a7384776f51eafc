//! Differential flatness of a multirotor: the attitude whose thrust (body z) produces an
//! acceleration with a given yaw, and its exact angular velocity and acceleration from
//! jerk and snap.

use glam::{DMat3, DQuat, DVec3};

use super::GRAVITY;

/// The thrust direction (body z): `a + g ẑ`, or world z if that vanishes (free fall).
#[inline]
fn thrust(a: DVec3) -> DVec3 {
    a + DVec3::new(0.0, 0.0, GRAVITY)
}

/// The multirotor attitude for world acceleration `a` and ZYX yaw `yaw`.
#[inline]
pub(super) fn rotation_from(a: DVec3, yaw: f64) -> DQuat {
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

pub(super) struct Attitude {
    pub(super) rotation: DQuat,
    pub(super) angular_velocity: DVec3,
    pub(super) angular_acceleration: DVec3,
}

/// Attitude and its body-frame angular velocity and acceleration from acceleration, jerk,
/// snap and yaw `[ψ, ψ̇, ψ̈]`. With `R = [x y z]`: `ω = (-y·ż, x·ż, y·ẋ)` and `α = ω̇`.
pub(super) fn attitude(a: DVec3, jerk: DVec3, snap: DVec3, yaw: [f64; 3]) -> Attitude {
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
