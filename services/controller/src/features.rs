//! The network's input vector, in this order:
//!
//! - 3200 depth pixels of the 80x40 panorama, row-major as in `Panorama::depth_lo`:
//!   range / 40 m clamped to [0, 1]; empty (0), negative or non-finite pixels are 0.
//!   40 m is the Mid-360's rated range at 10% reflectivity.
//! - 3 body-frame velocity components: `R_WB^T v_W / 5 m/s`, clamped to [-4, 4].
//! - 3 position variances (the covariance diagonal, entries 3..5 of the rotation-then-
//!   position order): `(log10(var / 1 m^2) + 4) / 4` clamped to [-1, 2], so that
//!   1 cm std is 0 and 1 m std is 1; a variance <= 0 maps to -1.
//! - 1 rotor angle, wrapped to [-pi, pi) and divided by pi.

use aeos_types::{Odometry, PANORAMA_LO_HEIGHT, PANORAMA_LO_WIDTH};
use std::f64::consts::PI;

/// Which encoding this is; weights files record the version they were trained on, and a
/// change to the encoding below must raise it.
pub const FEATURE_LAYOUT_VERSION: u32 = 1;

pub const DEPTH_INPUTS: usize = PANORAMA_LO_WIDTH * PANORAMA_LO_HEIGHT;
pub const STATE_INPUTS: usize = 7;
pub const NETWORK_INPUTS: usize = DEPTH_INPUTS + STATE_INPUTS;

pub const DEPTH_RANGE_M: f32 = 40.0;
pub const VELOCITY_SCALE_M_S: f64 = 5.0;
const VELOCITY_CLAMP: f64 = 4.0;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    #[error("{field} is not finite")]
    NonFinite { field: &'static str },
    #[error("odometry orientation has norm {norm}, not a rotation")]
    BadOrientation { norm: f64 },
}

/// One encoded network input.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkInput {
    pub depth: [f32; DEPTH_INPUTS],
    pub state: [f32; STATE_INPUTS],
}

impl Default for NetworkInput {
    fn default() -> Self {
        Self {
            depth: [0.0; DEPTH_INPUTS],
            state: [0.0; STATE_INPUTS],
        }
    }
}

impl NetworkInput {
    pub fn encode(
        &mut self,
        depth_lo: &[f32; DEPTH_INPUTS],
        odometry: &Odometry,
        rotor_angle: f64,
    ) -> Result<(), InputError> {
        self.encode_state(odometry, rotor_angle)?;
        self.encode_depth(depth_lo);
        Ok(())
    }

    pub fn encode_depth(&mut self, depth_lo: &[f32; DEPTH_INPUTS]) {
        const INV_RANGE: f32 = 1.0 / DEPTH_RANGE_M;
        for (dst, &range) in self.depth.iter_mut().zip(depth_lo) {
            // NaN fails the comparison and becomes 0 with the empty pixels.
            *dst = if range > 0.0 {
                (range * INV_RANGE).min(1.0)
            } else {
                0.0
            };
        }
    }

    pub fn encode_state(
        &mut self,
        odometry: &Odometry,
        rotor_angle: f64,
    ) -> Result<(), InputError> {
        if !rotor_angle.is_finite() {
            return Err(InputError::NonFinite {
                field: "rotor_angle",
            });
        }
        let velocity = body_velocity(odometry)?;
        for (dst, v) in self.state[..3].iter_mut().zip(velocity) {
            *dst = (v / VELOCITY_SCALE_M_S).clamp(-VELOCITY_CLAMP, VELOCITY_CLAMP) as f32;
        }
        for axis in 0..3 {
            let variance = odometry.covariance[(3 + axis) * 6 + 3 + axis];
            if variance.is_nan() {
                return Err(InputError::NonFinite {
                    field: "odometry.covariance",
                });
            }
            self.state[3 + axis] = variance_feature(variance);
        }
        let wrapped = (rotor_angle + PI).rem_euclid(2.0 * PI) - PI;
        self.state[6] = (wrapped / PI) as f32;
        Ok(())
    }
}

fn variance_feature(variance: f64) -> f32 {
    if variance <= 0.0 {
        return -1.0;
    }
    ((variance.log10() + 4.0) / 4.0).clamp(-1.0, 2.0) as f32
}

/// `R_WB^T v_W` from the odometry's world-frame velocity and xyzw orientation.
fn body_velocity(odometry: &Odometry) -> Result<[f64; 3], InputError> {
    if odometry.velocity.iter().any(|v| !v.is_finite()) {
        return Err(InputError::NonFinite {
            field: "odometry.velocity",
        });
    }
    let [x, y, z, w] = odometry.orientation;
    let norm = (x * x + y * y + z * z + w * w).sqrt();
    if !(norm.is_finite() && (norm - 1.0).abs() < 1e-3) {
        return Err(InputError::BadOrientation { norm });
    }
    let (x, y, z, w) = (x / norm, y / norm, z / norm, w / norm);
    // Rotating by the conjugate: v_B = v + 2 w (v x u) + 2 u x (u x v)... written as
    // t = 2 (u x v), v_B = v - w t + u x t with u = (x, y, z).
    let v = odometry.velocity;
    let t = [
        2.0 * (y * v[2] - z * v[1]),
        2.0 * (z * v[0] - x * v[2]),
        2.0 * (x * v[1] - y * v[0]),
    ];
    Ok([
        v[0] - w * t[0] + (y * t[2] - z * t[1]),
        v[1] - w * t[1] + (z * t[0] - x * t[2]),
        v[2] - w * t[2] + (x * t[1] - y * t[0]),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use bytemuck::Zeroable;

    #[test]
    fn body_velocity_undoes_a_yaw() {
        let mut odometry = Odometry::zeroed();
        // 90 degrees about z: body x points along world y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        odometry.orientation = [0.0, 0.0, h, h];
        odometry.velocity = [0.0, 2.0, 0.5];
        let v = body_velocity(&odometry).unwrap();
        assert!((v[0] - 2.0).abs() < 1e-12 && v[1].abs() < 1e-12 && (v[2] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn encoding_clamps_and_names_bad_fields() {
        let mut odometry = Odometry::zeroed();
        odometry.orientation = [0.0, 0.0, 0.0, 1.0];
        odometry.covariance[21] = 1e-4;
        odometry.covariance[28] = 1.0;
        odometry.covariance[35] = 0.0;
        let mut depth = [0.0f32; DEPTH_INPUTS];
        depth[0] = 20.0;
        depth[1] = 100.0;
        depth[2] = f32::NAN;
        let mut input = NetworkInput::default();
        input.encode(&depth, &odometry, 3.0 * PI).unwrap();
        assert_eq!(&input.depth[..3], &[0.5, 1.0, 0.0]);
        assert_eq!(&input.state[3..6], &[0.0, 1.0, -1.0]);
        assert!((input.state[6] + 1.0).abs() < 1e-6);
        odometry.velocity[1] = f64::NAN;
        let err = input.encode(&depth, &odometry, 0.0).unwrap_err();
        assert!(err.to_string().contains("odometry.velocity"), "{err}");
    }
}
