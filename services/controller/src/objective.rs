//! The MPC objective over the speeds omega_1..omega_T:
//!
//! ```text
//! J(omega) = sum_k [ w_unc C_unc(theta_k) + C_nn(dtheta_k, omega_k) + rho omega_k^2 ]
//! dtheta = A omega,  theta_k = theta_t + dtheta_k,  A = dt * lower-triangular ones
//! g = A^T v + (q_omega + 2 rho) omega + q_omega_lin,
//!     v_k = w_unc C_unc'(theta_k) + q_theta dtheta_k + q_theta_lin
//! H = A^T diag(q_theta + w_unc C_unc''(theta_k)) A + (q_omega + 2 rho) I
//! H_ij = dt^2 sum_{k >= max(i, j)} (q_theta + w_unc C_unc''(theta_k)) + delta_ij (q_omega + 2 rho)
//! ```
//!
//! with C_unc kink-smoothed ([`UncertaintyCost::smoothed`]).

use crate::cholesky::Matrix;
use crate::cost_nn::LearnedCost;
use crate::cost_unc::UncertaintyCost;

#[derive(Debug, Clone, Copy)]
pub struct Objective<'a> {
    pub dt: f64,
    pub rho: f64,
    pub w_unc: f64,
    pub theta: f64,
    pub uncertainty: Option<&'a UncertaintyCost>,
    pub learned: LearnedCost,
}

impl Objective<'_> {
    pub fn value(&self, omega: &[f64]) -> f64 {
        let l = &self.learned;
        let mut displacement = 0.0;
        let mut total = 0.0;
        for &w in omega {
            displacement += self.dt * w;
            if let Some(u) = self.uncertainty {
                total += self.w_unc * u.smoothed(self.theta + displacement).value;
            }
            total += l.value(displacement, w) + self.rho * w * w;
        }
        total
    }

    /// The value; fills `gradient` and `curvature` (w_unc C_unc''(theta_k), unclamped).
    pub fn gradient(&self, omega: &[f64], gradient: &mut [f64], curvature: &mut [f64]) -> f64 {
        let n = omega.len();
        let l = &self.learned;
        let mut displacement = 0.0;
        let mut total = 0.0;
        // gradient[k] first holds v_k, then the suffix sums are taken in place.
        for k in 0..n {
            let w = omega[k];
            displacement += self.dt * w;
            let (mut v, mut c) = (l.q_theta * displacement + l.q_theta_lin, 0.0);
            if let Some(u) = self.uncertainty {
                let piece = u.smoothed(self.theta + displacement);
                total += self.w_unc * piece.value;
                v += self.w_unc * piece.slope;
                c = self.w_unc * piece.curvature;
            }
            total += l.value(displacement, w) + self.rho * w * w;
            gradient[k] = v;
            curvature[k] = c;
        }
        let diagonal = l.q_omega + 2.0 * self.rho;
        let mut suffix = 0.0;
        for k in (0..n).rev() {
            suffix += gradient[k];
            gradient[k] = self.dt * suffix + diagonal * omega[k] + l.q_omega_lin;
        }
        total
    }

    /// The leading n x n block of H from `curvature`; negative curvature (the rounded
    /// top of a concave kink) is dropped when `convexify`, which keeps the Newton model
    /// positive definite.
    pub fn hessian(&self, curvature: &[f64], convexify: bool, out: &mut Matrix) {
        let n = curvature.len();
        let dt2 = self.dt * self.dt;
        let diagonal = self.learned.q_omega + 2.0 * self.rho;
        let mut suffix = 0.0;
        for m in (0..n).rev() {
            let c = if convexify {
                curvature[m].max(0.0)
            } else {
                curvature[m]
            };
            suffix += self.learned.q_theta + c;
            // Every (i, m) and (m, i) with i <= m has max(i, j) = m.
            let entry = dt2 * suffix;
            for row in &mut out[..m] {
                row[m] = entry;
            }
            for v in &mut out[m][..m] {
                *v = entry;
            }
            out[m][m] = entry + diagonal;
        }
    }

    /// d g_j / d phi_p for phi = (q_theta, q_omega, q_theta_lin, q_omega_lin).
    pub fn mixed_derivatives(&self, omega: &[f64], out: &mut [[f64; 4]]) {
        let n = omega.len();
        let mut displacement = 0.0;
        for k in 0..n {
            displacement += self.dt * omega[k];
            out[k][0] = displacement;
        }
        let (mut suffix_displacement, mut suffix_count) = (0.0, 0.0);
        for k in (0..n).rev() {
            suffix_displacement += out[k][0];
            suffix_count += 1.0;
            out[k] = [
                self.dt * suffix_displacement,
                omega[k],
                self.dt * suffix_count,
                1.0,
            ];
        }
    }
}
