//! `tr(A^-1)` of a symmetric positive definite 6x6 matrix.
//!
//! With `A = L L^T`, `A^-1 = L^-T L^-1` and `tr(A^-1) = |L^-1|_F^2`: one Cholesky factor
//! and one triangular inverse, written out for the fixed size (nalgebra's general
//! `cholesky().inverse()` took a third of the sampler's time for 72 angles).

use nalgebra::Matrix6;

/// `tr(A^-1)` from the lower triangle of `A`; `None` when `A` is not numerically positive
/// definite.
#[allow(clippy::needless_range_loop)] // triangular index ranges read best as in the maths
pub fn trace_of_inverse(a: &Matrix6<f64>) -> Option<f64> {
    let mut l = [[0.0f64; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let mut sum = a[(i, j)];
            for k in 0..j {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                if sum.is_nan() || sum <= 0.0 {
                    return None;
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    // Columns of L^-1 by forward substitution; only the squares are kept.
    let mut inverse = [[0.0f64; 6]; 6];
    let mut trace = 0.0;
    for j in 0..6 {
        for i in j..6 {
            let mut sum = if i == j { 1.0 } else { 0.0 };
            for k in j..i {
                sum -= l[i][k] * inverse[k][j];
            }
            inverse[i][j] = sum / l[i][i];
            trace += inverse[i][j] * inverse[i][j];
        }
    }
    trace.is_finite().then_some(trace)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector6;
    use proptest::prelude::*;

    #[test]
    fn trace_of_inverse_of_a_diagonal() {
        let a = Matrix6::from_diagonal(&Vector6::new(1.0, 2.0, 4.0, 0.5, 10.0, 8.0));
        let expected = 1.0 + 0.5 + 0.25 + 2.0 + 0.1 + 0.125;
        assert!((trace_of_inverse(&a).unwrap_or(f64::NAN) - expected).abs() < 1e-12);
        assert_eq!(trace_of_inverse(&Matrix6::zeros()), None);
        let mut nan = Matrix6::identity();
        nan[(3, 3)] = f64::NAN;
        assert_eq!(trace_of_inverse(&nan), None);
    }

    proptest! {
        #[test]
        fn matches_the_general_inverse(entries in proptest::collection::vec(-3.0f64..3.0, 36)) {
            let b = Matrix6::from_column_slice(&entries);
            let a = b * b.transpose() + Matrix6::identity() * 0.1;
            let expected = a.try_inverse().map(|inverse| inverse.trace()).unwrap_or(f64::NAN);
            let got = trace_of_inverse(&a).unwrap_or(f64::NAN);
            prop_assert!((got - expected).abs() <= 1e-9 * expected.abs(), "{got} vs {expected}");
        }
    }
}
