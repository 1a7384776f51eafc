//! The odometry's pose covariance as prior information in the sampler's frame.
//!
//! The odometry orders its error (rotation x y z, position x y z) with the rotation error
//! on the right (body frame) and the position error in the world frame. The sampler's
//! translation block is body-frame, `delta_t_world = R_world_from_body delta_t_body`, so
//! with `T = diag(I, R_world_from_body)` the prior information becomes `T^T Sigma^-1 T`.

use aeos_types::Odometry;
use nalgebra::{Matrix6, Quaternion, Rotation3, UnitQuaternion};

use crate::error::UncertaintyError;

/// Prior information `Sigma^-1` on (rotation, body-frame translation), 1/rad^2 and 1/m^2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PriorInformation {
    information_in_body: Matrix6<f64>,
}

impl PriorInformation {
    /// From an odometry message's covariance and orientation.
    pub fn from_odometry(odometry: &Odometry) -> Result<Self, UncertaintyError> {
        let world_from_body = rotation_of(&odometry.orientation).ok_or(
            UncertaintyError::InvalidPrior("orientation is not a unit quaternion"),
        )?;
        let covariance = Matrix6::from_row_slice(&odometry.covariance);
        let information = information_of(&covariance)?;
        let mut change = Matrix6::identity();
        change
            .fixed_view_mut::<3, 3>(3, 3)
            .copy_from(world_from_body.matrix());
        Ok(Self {
            information_in_body: change.transpose() * information * change,
        })
    }

    /// From a covariance already on (rotation, body-frame translation).
    pub fn from_covariance_in_body(covariance: &Matrix6<f64>) -> Result<Self, UncertaintyError> {
        Ok(Self {
            information_in_body: information_of(covariance)?,
        })
    }

    pub fn information_in_body(&self) -> &Matrix6<f64> {
        &self.information_in_body
    }
}

/// The rotation of a quaternion given as x, y, z, w, if it is near unit length.
pub(crate) fn rotation_of(orientation: &[f64; 4]) -> Option<Rotation3<f64>> {
    let [x, y, z, w] = *orientation;
    let quaternion = Quaternion::new(w, x, y, z);
    let norm = quaternion.norm();
    (norm.is_finite() && norm > 0.5 && norm < 2.0)
        .then(|| UnitQuaternion::from_quaternion(quaternion).to_rotation_matrix())
}

fn information_of(covariance: &Matrix6<f64>) -> Result<Matrix6<f64>, UncertaintyError> {
    if covariance.iter().any(|c| !c.is_finite()) {
        return Err(UncertaintyError::InvalidPrior("covariance is not finite"));
    }
    let symmetric = (covariance + covariance.transpose()) * 0.5;
    let information = symmetric
        .cholesky()
        .ok_or(UncertaintyError::InvalidPrior(
            "covariance is not positive definite",
        ))?
        .inverse();
    if information.iter().any(|c| !c.is_finite()) {
        return Err(UncertaintyError::InvalidPrior("covariance is singular"));
    }
    Ok(information)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bytemuck::Zeroable;
    use nalgebra::Matrix3;

    fn odometry_with(covariance: Matrix6<f64>, world_from_body: UnitQuaternion<f64>) -> Odometry {
        let mut odometry = Odometry::zeroed();
        let q = world_from_body.quaternion();
        odometry.orientation = [q.i, q.j, q.k, q.w];
        for r in 0..6 {
            for c in 0..6 {
                odometry.covariance[r * 6 + c] = covariance[(r, c)];
            }
        }
        odometry
    }

    #[test]
    fn world_position_variance_turns_into_the_body_frame() {
        // 1 m^2 along world x only; the body is yawed 90 deg, so world x is body -y.
        let mut covariance = Matrix6::from_diagonal_element(1e-2);
        covariance[(3, 3)] = 1.0;
        let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let prior = PriorInformation::from_odometry(&odometry_with(covariance, yaw)).unwrap();
        let information = prior.information_in_body();
        assert!((information[(3, 3)] - 100.0).abs() < 1e-9);
        assert!((information[(4, 4)] - 1.0).abs() < 1e-9);
        assert!((information[(5, 5)] - 100.0).abs() < 1e-9);
        let rotation_block = information.fixed_view::<3, 3>(0, 0).into_owned();
        assert!((rotation_block - Matrix3::identity() * 100.0).norm() < 1e-9);
    }

    #[test]
    fn bad_covariances_are_refused() {
        let identity = UnitQuaternion::identity();
        let mut nan = Matrix6::identity();
        nan[(2, 2)] = f64::NAN;
        assert!(PriorInformation::from_odometry(&odometry_with(nan, identity)).is_err());
        let singular = Matrix6::zeros();
        assert!(PriorInformation::from_odometry(&odometry_with(singular, identity)).is_err());
        let mut no_orientation = odometry_with(Matrix6::identity(), identity);
        no_orientation.orientation = [0.0; 4];
        assert!(PriorInformation::from_odometry(&no_orientation).is_err());
    }
}
