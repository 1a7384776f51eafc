//! The one rigid-transform type, named by what it maps: `world_from_body`,
//! `body_from_lidar`, `rotor_from_lidar`.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// A rigid transform `p -> rotation * p + translation`, a glam unit quaternion and a
/// translation. `a_from_c = a_from_b.compose(&b_from_c)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "RigidTransformToml", into = "RigidTransformToml")]
pub struct RigidTransform {
    pub rotation: DQuat,
    pub translation: DVec3,
}

impl RigidTransform {
    pub const IDENTITY: RigidTransform = RigidTransform {
        rotation: DQuat::IDENTITY,
        translation: DVec3::ZERO,
    };

    pub const fn new(rotation: DQuat, translation: DVec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// A pose as the wire messages carry it: position, and quaternion x, y, z, w.
    pub fn from_position_xyzw(position: [f64; 3], orientation_xyzw: [f64; 4]) -> Self {
        let [x, y, z, w] = orientation_xyzw;
        Self::new(DQuat::from_xyzw(x, y, z, w), DVec3::from(position))
    }

    #[inline]
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    #[inline]
    pub fn transform_vector(&self, v: DVec3) -> DVec3 {
        self.rotation * v
    }

    /// `self * other`: first `other`, then `self`.
    #[inline]
    pub fn compose(&self, other: &RigidTransform) -> RigidTransform {
        RigidTransform {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    #[inline]
    pub fn inverse(&self) -> RigidTransform {
        let rotation = self.rotation.inverse();
        RigidTransform {
            rotation,
            translation: -(rotation * self.translation),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.rotation.is_finite() && self.translation.is_finite()
    }
}

/// How a transform is written in TOML: the quaternion x, y, z, w and the translation in m.
/// Rust prints floats in their shortest round-trip form, so a transform read back is
/// bit for bit the one written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigidTransformToml {
    rotation_xyzw: [f64; 4],
    translation_m: [f64; 3],
}

impl From<RigidTransformToml> for RigidTransform {
    fn from(t: RigidTransformToml) -> Self {
        Self::from_position_xyzw(t.translation_m, t.rotation_xyzw)
    }
}

impl From<RigidTransform> for RigidTransformToml {
    fn from(t: RigidTransform) -> Self {
        Self {
            rotation_xyzw: t.rotation.to_array(),
            translation_m: t.translation.to_array(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn transform(ax: f64, ay: f64, az: f64, angle: f64, t: [f64; 3]) -> RigidTransform {
        let axis = DVec3::new(ax, ay, az + 1e-3).normalize();
        RigidTransform::new(DQuat::from_axis_angle(axis, angle), DVec3::from(t))
    }

    proptest! {
        #[test]
        fn composition_maps_like_applying_in_turn(
            a in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -3.0..3.0f64),
            b in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -3.0..3.0f64),
            p in prop::array::uniform3(-10.0..10.0f64),
        ) {
            let x = transform(a.0, a.1, a.2, a.3, [1.0, -2.0, 3.0]);
            let y = transform(b.0, b.1, b.2, b.3, [-0.5, 0.25, 4.0]);
            let p = DVec3::from(p);
            let composed = x.compose(&y).transform_point(p);
            let in_turn = x.transform_point(y.transform_point(p));
            prop_assert!((composed - in_turn).length() < 1e-9);
            let back = x.inverse().transform_point(x.transform_point(p));
            prop_assert!((back - p).length() < 1e-9);
        }

        #[test]
        fn toml_gives_back_the_same_bits(
            a in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -3.0..3.0f64),
            t in prop::array::uniform3(-10.0..10.0f64),
        ) {
            #[derive(Serialize, Deserialize)]
            struct Holder { t: RigidTransform }
            let x = transform(a.0, a.1, a.2, a.3, t);
            let text = toml::to_string(&Holder { t: x }).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let back: Holder = toml::from_str(&text).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(back.t.rotation.to_array().map(f64::to_bits), x.rotation.to_array().map(f64::to_bits));
            prop_assert_eq!(back.t.translation.to_array().map(f64::to_bits), x.translation.to_array().map(f64::to_bits));
        }
    }
}
