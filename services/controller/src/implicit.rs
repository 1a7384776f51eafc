//! The implicit-function-theorem gradient of the MPC solution with respect to the learned
//! cost's coefficients phi = (q_theta, q_omega, q_theta_lin, q_omega_lin).
//!
//! At a minimiser the free speeds satisfy g_F(omega*, phi) = 0, so
//! d omega*_F / d phi = -(H_FF)^-1 d g_F / d phi, with H the exact Hessian (including the
//! curvature of C_unc's rounded kinks); speeds held by an active bound do not move
//! (gradient 0). Valid where the active set and C_unc's pieces do not change under a small
//! change of phi, which is almost everywhere.

use crate::cholesky::{self, Matrix};
use crate::mpc::{MpcProblem, MpcSolver, MAX_HORIZON};

/// A speed within this distance (rad/s) of a bound, with the gradient pushing outward,
/// counts as held by the bound.
const AT_BOUND: f64 = 1e-9;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImplicitError {
    #[error(
        "the reduced Hessian is not positive definite: the solution is not a strict local minimum"
    )]
    NotPositiveDefinite,
}

/// `d omega*_k / d phi_p` for k < horizon, p < 4.
#[derive(Debug, Clone)]
pub struct ImplicitGradient {
    horizon: usize,
    jacobian: [[f64; 4]; MAX_HORIZON],
}

impl ImplicitGradient {
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// d omega*_k / d phi.
    pub fn row(&self, k: usize) -> [f64; 4] {
        self.jacobian[k]
    }

    /// d omega*_1 / d phi: the gradient of the applied command.
    pub fn first_command(&self) -> [f64; 4] {
        self.jacobian[0]
    }
}

/// The gradient at `solver`'s last solution of `problem` (the same problem it solved).
pub fn implicit_gradient(
    solver: &MpcSolver,
    problem: &MpcProblem,
) -> Result<ImplicitGradient, ImplicitError> {
    let omega = solver.solution();
    let n = omega.len();
    let (lower, upper) = solver.bounds();
    let objective = solver.objective(problem);
    let mut gradient = [0.0; MAX_HORIZON];
    let mut curvature = [0.0; MAX_HORIZON];
    objective.gradient(omega, &mut gradient[..n], &mut curvature[..n]);
    let mut hessian: Matrix = [[0.0; MAX_HORIZON]; MAX_HORIZON];
    objective.hessian(&curvature[..n], false, &mut hessian);
    let mut mixed = [[0.0; 4]; MAX_HORIZON];
    objective.mixed_derivatives(omega, &mut mixed[..n]);

    let mut free = [0usize; MAX_HORIZON];
    let mut free_count = 0;
    for k in 0..n {
        let held = (omega[k] - lower[k] <= AT_BOUND && gradient[k] >= 0.0)
            || (upper[k] - omega[k] <= AT_BOUND && gradient[k] <= 0.0);
        if !held {
            free[free_count] = k;
            free_count += 1;
        }
    }
    let free = &free[..free_count];
    let mut reduced: Matrix = [[0.0; MAX_HORIZON]; MAX_HORIZON];
    for (a, &i) in free.iter().enumerate() {
        for (b, &j) in free.iter().enumerate() {
            reduced[a][b] = hessian[i][j];
        }
    }
    if !cholesky::factor(&mut reduced, free_count) {
        return Err(ImplicitError::NotPositiveDefinite);
    }
    let mut jacobian = [[0.0; 4]; MAX_HORIZON];
    let mut column = [0.0; MAX_HORIZON];
    for p in 0..4 {
        for (a, &i) in free.iter().enumerate() {
            column[a] = -mixed[i][p];
        }
        cholesky::solve(&reduced, free_count, &mut column[..free_count]);
        for (a, &i) in free.iter().enumerate() {
            jacobian[i][p] = column[a];
        }
    }
    Ok(ImplicitGradient {
        horizon: n,
        jacobian,
    })
}
