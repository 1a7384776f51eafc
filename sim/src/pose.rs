use glam::{DQuat, DVec3};

/// A rigid transform named by what it maps: `world_from_body.transform_point(p_body)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub rotation: DQuat,
    pub translation: DVec3,
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        rotation: DQuat::IDENTITY,
        translation: DVec3::ZERO,
    };

    pub fn new(rotation: DQuat, translation: DVec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    pub fn transform_vector(&self, v: DVec3) -> DVec3 {
        self.rotation * v
    }

    /// `self * other`: first `other`, then `self` (`a_from_c = a_from_b * b_from_c`).
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    pub fn inverse(&self) -> Pose {
        let rotation = self.rotation.inverse();
        Pose {
            rotation,
            translation: -(rotation * self.translation),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.rotation.is_finite() && self.translation.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pose(ax: f64, ay: f64, az: f64, angle: f64, t: [f64; 3]) -> Pose {
        let axis = DVec3::new(ax, ay, az + 1e-3).normalize();
        Pose::new(DQuat::from_axis_angle(axis, angle), DVec3::from(t))
    }

    proptest! {
        #[test]
        fn composition_maps_like_applying_in_turn(
            a in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -3.0..3.0f64),
            b in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -3.0..3.0f64),
            p in prop::array::uniform3(-10.0..10.0f64),
        ) {
            let x = pose(a.0, a.1, a.2, a.3, [1.0, -2.0, 3.0]);
            let y = pose(b.0, b.1, b.2, b.3, [-0.5, 0.25, 4.0]);
            let p = DVec3::from(p);
            let composed = x.compose(&y).transform_point(p);
            let in_turn = x.transform_point(y.transform_point(p));
            prop_assert!((composed - in_turn).length() < 1e-9);
            let back = x.inverse().transform_point(x.transform_point(p));
            prop_assert!((back - p).length() < 1e-9);
        }
    }
}
