//! Our frames to PX4's: the world (gravity-aligned, z up, x forward at the start, y left:
//! FLU/ENU-like) becomes the local FRD frame (x forward at the start, y right, z down:
//! `MAV_FRAME_LOCAL_FRD`), the FLU body becomes the FRD body (`MAV_FRAME_BODY_FRD`).
//!
//! Both changes are the same proper rotation, pi about x: `FLIP = diag(1, -1, -1)`, so
//! `local_frd_from_world = FLIP` and `body_flu_from_body_frd = FLIP`. Hence
//!
//! - position: `p_local = FLIP p_world`
//! - orientation: `local_frd_from_body_frd = FLIP world_from_body FLIP` (a yaw of +a about
//!   the world's z up is a yaw of -a about the local frame's z down)
//! - velocity, in the FRD body: `v_frd = FLIP body_from_world v_world`
//! - the pose covariance, (rotation error in the body, position error in the world), turns
//!   into (position error in the local frame, rotation error in the FRD body), the order
//!   MAVLink's `pose_covariance` states (x, y, z, roll, pitch, yaw), as `T C T^T`.

use glam::{DMat3, DQuat, DVec3};

/// The rotation by pi about x, `diag(1, -1, -1)`, as a quaternion (w = 0, x = 1).
const FLIP: DQuat = DQuat::from_xyzw(1.0, 0.0, 0.0, 0.0);

/// Signs of `diag(1, -1, -1)`.
const FLIP_SIGNS: [f64; 3] = [1.0, -1.0, -1.0];

/// A world-frame position in the local FRD frame.
pub fn position_in_local_frd(position_in_world: DVec3) -> DVec3 {
    DVec3::new(
        position_in_world.x,
        -position_in_world.y,
        -position_in_world.z,
    )
}

/// `world_from_body` (FLU body in the z-up world) as `local_frd_from_body_frd`, normalised
/// with w >= 0. None when the quaternion is not finite or has no length.
pub fn orientation_in_local_frd(world_from_body: DQuat) -> Option<DQuat> {
    let length = world_from_body.length();
    if !length.is_finite() || length < 1e-9 {
        return None;
    }
    let q = FLIP * (world_from_body / length) * FLIP;
    Some(if q.w < 0.0 { -q } else { q })
}

/// A world-frame velocity expressed in the FRD body frame.
pub fn velocity_in_body_frd(world_from_body: DQuat, velocity_in_world: DVec3) -> DVec3 {
    let in_body_flu = world_from_body.inverse() * velocity_in_world;
    DVec3::new(in_body_flu.x, -in_body_flu.y, -in_body_flu.z)
}

/// A body-frame (FLU) angular rate in the FRD body frame.
pub fn angular_rate_in_body_frd(rate_in_body_flu: DVec3) -> DVec3 {
    DVec3::new(rate_in_body_flu.x, -rate_in_body_flu.y, -rate_in_body_flu.z)
}

/// MAVLink's `pose_covariance` from ours.
///
/// `covariance` is our 6x6, row-major, ordered (rotation x y z, position x y z), the
/// rotation error on the right (in the FLU body), the position error in the world.
/// The result is the upper-right triangle, row-major, of the 6x6 ordered (x, y, z, roll,
/// pitch, yaw) with the position in the local FRD frame and the small-angle rotation error
/// in the FRD body: indices 0, 6, 11, 15, 18, 20 are the variances. None when an entry is
/// not finite.
pub fn pose_covariance_urt(covariance: &[f64; 36]) -> Option<[f64; 21]> {
    if covariance.iter().any(|c| !c.is_finite()) {
        return None;
    }
    // `T` maps our error vector to MAVLink's: new[i] = sign[i] * old[source[i]].
    const SOURCE: [usize; 6] = [3, 4, 5, 0, 1, 2];
    let sign = |i: usize| FLIP_SIGNS[i % 3];
    let mut out = [0.0; 21];
    let mut k = 0;
    for row in 0..6 {
        for col in row..6 {
            out[k] = sign(row) * sign(col) * covariance[SOURCE[row] * 6 + SOURCE[col]];
            k += 1;
        }
    }
    Some(out)
}

/// The full symmetric 6x6 (row-major) of an upper-right triangle, for checks.
pub fn urt_to_full(urt: &[f64; 21]) -> [f64; 36] {
    let mut full = [0.0; 36];
    let mut k = 0;
    for row in 0..6 {
        for col in row..6 {
            full[row * 6 + col] = urt[k];
            full[col * 6 + row] = urt[k];
            k += 1;
        }
    }
    full
}

/// `local_frd_from_world` as a matrix (for tests and the docs).
pub fn local_frd_from_world() -> DMat3 {
    DMat3::from_diagonal(DVec3::from(FLIP_SIGNS))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-12
    }

    fn yaw(angle: f64) -> DQuat {
        DQuat::from_rotation_z(angle)
    }

    /// Yaw of a quaternion about its frame's z axis (z up for ours, z down for FRD).
    fn yaw_of(q: DQuat) -> f64 {
        let forward = q * DVec3::X;
        forward.y.atan2(forward.x)
    }

    #[test]
    fn forward_stays_forward_and_north_stays_north() {
        // Level, yaw 0, moving along the world's +x (the body's +x).
        let q = DQuat::IDENTITY;
        let v = velocity_in_body_frd(q, DVec3::new(2.0, 0.0, 0.0));
        assert!(close(v, DVec3::new(2.0, 0.0, 0.0)), "{v}");
        let p = position_in_local_frd(DVec3::new(5.0, 0.0, 0.0));
        assert!(close(p, DVec3::new(5.0, 0.0, 0.0)), "{p}");
        let attitude = orientation_in_local_frd(q).unwrap();
        assert!((attitude.dot(DQuat::IDENTITY).abs() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn left_becomes_negative_right_and_up_becomes_negative_down() {
        let q = DQuat::IDENTITY;
        let left = velocity_in_body_frd(q, DVec3::new(0.0, 1.5, 0.0));
        assert!(close(left, DVec3::new(0.0, -1.5, 0.0)), "{left}");
        let up = velocity_in_body_frd(q, DVec3::new(0.0, 0.0, 0.5));
        assert!(close(up, DVec3::new(0.0, 0.0, -0.5)), "{up}");
        let p = position_in_local_frd(DVec3::new(0.0, 3.0, 2.0));
        assert!(close(p, DVec3::new(0.0, -3.0, -2.0)), "{p}");
    }

    #[test]
    fn a_left_yaw_of_90_degrees_is_a_yaw_of_minus_90_in_frd() {
        let q = orientation_in_local_frd(yaw(FRAC_PI_2)).unwrap();
        assert!((yaw_of(q) + FRAC_PI_2).abs() < 1e-12, "{}", yaw_of(q));
        // The FRD body's forward axis points along the local frame's -y (left of the start).
        assert!(close(q * DVec3::X, DVec3::new(0.0, -1.0, 0.0)));
        // Level: the FRD body's z (down) stays the local frame's z (down).
        assert!(close(q * DVec3::Z, DVec3::Z));
    }

    #[test]
    fn velocity_is_in_the_body_after_a_yaw() {
        // Yawed +90 (facing the world's +y) and moving along the world's +y: forward.
        let v = velocity_in_body_frd(yaw(FRAC_PI_2), DVec3::new(0.0, 1.0, 0.0));
        assert!(close(v, DVec3::new(1.0, 0.0, 0.0)), "{v}");
        // Moving along the world's +x is then to the body's right: +y in FRD.
        let v = velocity_in_body_frd(yaw(FRAC_PI_2), DVec3::new(1.0, 0.0, 0.0));
        assert!(close(v, DVec3::new(0.0, 1.0, 0.0)), "{v}");
    }

    #[test]
    fn the_attitude_maps_body_vectors_like_the_frames_do() {
        // For any attitude, local_frd_from_body_frd * v_frd == FLIP * world_from_body * v_flu.
        let q = DQuat::from_euler(glam::EulerRot::ZYX, 0.7, -0.3, 0.2);
        let attitude = orientation_in_local_frd(q).unwrap();
        for v_flu in [DVec3::X, DVec3::Y, DVec3::Z, DVec3::new(0.3, -2.0, 1.1)] {
            let v_frd = angular_rate_in_body_frd(v_flu);
            let through_ours = local_frd_from_world() * (q * v_flu);
            assert!(close(attitude * v_frd, through_ours));
        }
    }

    #[test]
    fn a_bad_quaternion_has_no_orientation() {
        assert!(orientation_in_local_frd(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0)).is_none());
        assert!(orientation_in_local_frd(DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0)).is_none());
        // Not unit length: normalised.
        let q = orientation_in_local_frd(DQuat::from_xyzw(0.0, 0.0, 0.0, 2.0)).unwrap();
        assert!((q.length() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_diagonal_covariance_lands_on_mavlinks_diagonal() {
        // (rot x, rot y, rot z, pos x, pos y, pos z) variances.
        let variances = [0.01, 0.02, 0.03, 1.0, 2.0, 3.0];
        let mut ours = [0.0; 36];
        for (i, v) in variances.iter().enumerate() {
            ours[i * 7] = *v;
        }
        let urt = pose_covariance_urt(&ours).unwrap();
        // x, y, z, roll, pitch, yaw at 0, 6, 11, 15, 18, 20.
        let expected = [
            (0, 1.0),
            (6, 2.0),
            (11, 3.0),
            (15, 0.01),
            (18, 0.02),
            (20, 0.03),
        ];
        for (index, value) in expected {
            assert_eq!(urt[index], value, "index {index}");
        }
        let off_diagonal: f64 = (0..21)
            .filter(|i| !expected.iter().any(|(j, _)| j == i))
            .map(|i| urt[i].abs())
            .sum();
        assert_eq!(off_diagonal, 0.0);
    }

    #[test]
    fn correlations_follow_the_flipped_axes() {
        let mut ours = [0.0; 36];
        for i in 0..6 {
            ours[i * 7] = 1.0;
        }
        let mut set = |a: usize, b: usize, v: f64| {
            ours[a * 6 + b] = v;
            ours[b * 6 + a] = v;
        };
        set(3, 4, 0.5); // world x with world y: x with -y in FRD
        set(0, 3, 0.25); // body roll axis with world x: both unflipped
        set(2, 4, 0.125); // body z rotation with world y: both flipped
        let full = urt_to_full(&pose_covariance_urt(&ours).unwrap());
        assert_eq!(full[1], -0.5); // (x, y)
        assert_eq!(full[3], 0.25); // (x, roll)
        assert_eq!(full[6 + 5], 0.125); // (y, yaw)
    }

    #[test]
    fn a_correlated_covariance_stays_symmetric_positive_semidefinite() {
        // C = A A^T for a dense A: full rank, strongly correlated.
        let mut a = [[0.0; 6]; 6];
        for (i, row) in a.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = ((i * 7 + j * 3) as f64 * 0.37).sin() + if i == j { 1.5 } else { 0.0 };
            }
        }
        let mut ours = [0.0; 36];
        for i in 0..6 {
            for j in 0..6 {
                ours[i * 6 + j] = (0..6).map(|k| a[i][k] * a[j][k]).sum();
            }
        }
        let full = urt_to_full(&pose_covariance_urt(&ours).unwrap());
        let m = nalgebra::Matrix6::from_row_slice(&full);
        assert_eq!(m, m.transpose());
        let eigen = m.symmetric_eigen();
        let min = eigen.eigenvalues.min();
        assert!(min > 0.0, "smallest eigenvalue {min}");
        // A similarity transform keeps the spectrum.
        let before = nalgebra::Matrix6::from_row_slice(&ours).symmetric_eigen();
        let mut x: Vec<f64> = eigen.eigenvalues.iter().copied().collect();
        let mut y: Vec<f64> = before.eigenvalues.iter().copied().collect();
        x.sort_by(f64::total_cmp);
        y.sort_by(f64::total_cmp);
        for (p, q) in x.iter().zip(&y) {
            assert!((p - q).abs() < 1e-9 * q.abs().max(1.0));
        }
    }

    #[test]
    fn a_covariance_with_nan_is_unknown() {
        let mut ours = [0.0; 36];
        ours[7] = f64::NAN;
        assert!(pose_covariance_urt(&ours).is_none());
    }
}
