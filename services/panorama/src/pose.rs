//! The body pose a panorama is centred on.

use aeos_types::RigidTransform;
use glam::{DQuat, DVec3, Mat3, Vec3};

use crate::PanoramaError;

/// Quaternions whose norm is further than this from 1 are rejected rather than normalised.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-2;

/// The position and the normalised orientation of a `world_from_body` pose, or an error
/// naming what is wrong.
pub fn validated(world_from_body: &RigidTransform) -> Result<(DVec3, DQuat), PanoramaError> {
    let position = world_from_body.translation.to_array();
    let orientation = world_from_body.rotation.to_array();
    if !position.iter().all(|c| c.is_finite()) {
        let [x, y, z] = position;
        return Err(PanoramaError::NonFinitePose {
            field: "position",
            value: [x, y, z, 0.0],
        });
    }
    if !orientation.iter().all(|c| c.is_finite()) {
        return Err(PanoramaError::NonFinitePose {
            field: "orientation",
            value: orientation,
        });
    }
    let orientation = DQuat::from_array(orientation);
    let norm = orientation.length();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(PanoramaError::DegenerateQuaternion { norm });
    }
    Ok((DVec3::from_array(position), orientation / norm))
}

/// `body_from_world` in single precision, for the per-point transform.
#[derive(Debug, Clone, Copy)]
pub struct BodyFromWorld {
    /// The body's position in the world (subtracted before rotating, so that points far
    /// from the world origin keep their precision relative to the body).
    pub body_position: Vec3,
    pub rotation: Mat3,
}

impl BodyFromWorld {
    pub fn inverse_of(position: DVec3, orientation: DQuat) -> Self {
        Self {
            body_position: position.as_vec3(),
            rotation: glam::DMat3::from_quat(orientation.inverse()).as_mat3(),
        }
    }

    /// `point_in_body` of `point_in_world`.
    #[inline(always)]
    pub fn apply(&self, point_in_world: [f32; 3]) -> [f32; 3] {
        let [c0, c1, c2] = self.rotation.to_cols_array_2d();
        let o = self.body_position;
        let d = [
            point_in_world[0] - o.x,
            point_in_world[1] - o.y,
            point_in_world[2] - o.z,
        ];
        [
            c0[0] * d[0] + c1[0] * d[1] + c2[0] * d[2],
            c0[1] * d[0] + c1[1] * d[1] + c2[1] * d[2],
            c0[2] * d[0] + c1[2] * d[1] + c2[2] * d[2],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_position_and_zero_quaternion_are_rejected() {
        let nan = RigidTransform::from_position_xyzw([0.0, f64::NAN, 0.0], [0.0, 0.0, 0.0, 1.0]);
        assert!(matches!(
            validated(&nan),
            Err(PanoramaError::NonFinitePose {
                field: "position",
                ..
            })
        ));
        let inf = RigidTransform::from_position_xyzw([0.0; 3], [0.0, f64::INFINITY, 0.0, 1.0]);
        assert!(matches!(
            validated(&inf),
            Err(PanoramaError::NonFinitePose {
                field: "orientation",
                ..
            })
        ));
        let zero = RigidTransform::from_position_xyzw([0.0; 3], [0.0; 4]);
        assert_eq!(
            validated(&zero),
            Err(PanoramaError::DegenerateQuaternion { norm: 0.0 })
        );
    }

    #[test]
    fn body_from_world_moves_to_the_body_and_rotates_by_the_inverse_orientation() {
        let position = DVec3::new(10.0, -2.0, 1.5);
        let orientation = DQuat::from_rotation_z(0.7) * DQuat::from_rotation_x(-0.2);
        let point_in_body = DVec3::new(1.0, 2.0, -0.5);
        let point_in_world = position + orientation * point_in_body;
        let body_from_world = BodyFromWorld::inverse_of(position, orientation);
        let got = body_from_world.apply(point_in_world.as_vec3().to_array());
        let got = DVec3::from_array(got.map(f64::from));
        assert!(
            (got - point_in_body).length() < 1e-5,
            "{got} != {point_in_body}"
        );
    }

    #[test]
    fn nearly_unit_quaternion_is_normalised() {
        let pose = RigidTransform::from_position_xyzw([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.005]);
        let (position, orientation) = validated(&pose).expect("valid pose");
        assert_eq!(position, DVec3::new(1.0, 2.0, 3.0));
        assert!((orientation.length() - 1.0).abs() < 1e-12);
    }
}
