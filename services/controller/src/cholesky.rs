//! In-place Cholesky factorisation and solves on a fixed-capacity square matrix.
#![allow(clippy::needless_range_loop)] // Index arithmetic is the algorithm.

use crate::mpc::MAX_HORIZON;

pub type Matrix = [[f64; MAX_HORIZON]; MAX_HORIZON];

/// Replaces the leading n x n block of the symmetric matrix `a` by its lower Cholesky
/// factor L (a = L L^T). `false` if it is not positive definite.
pub fn factor(a: &mut Matrix, n: usize) -> bool {
    for j in 0..n {
        let mut diagonal = a[j][j];
        for k in 0..j {
            diagonal -= a[j][k] * a[j][k];
        }
        if !(diagonal > 0.0 && diagonal.is_finite()) {
            return false;
        }
        let l_jj = diagonal.sqrt();
        a[j][j] = l_jj;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / l_jj;
        }
    }
    true
}

/// Solves L L^T x = b in place with the factor from [`factor`].
pub fn solve(l: &Matrix, n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * b[k];
        }
        b[i] = s / l[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k][i] * b[k];
        }
        b[i] = s / l[i][i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_spd_system() {
        let mut a: Box<Matrix> = Box::new([[0.0; MAX_HORIZON]; MAX_HORIZON]);
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        for i in 0..3 {
            a[i][..3].copy_from_slice(&m[i]);
        }
        let x = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| m[i][j] * x[j]).sum())
            .collect();
        assert!(factor(&mut a, 3));
        solve(&a, 3, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14);
        }
        a[0][0] = -1.0;
        assert!(!factor(&mut a, 1));
    }
}
