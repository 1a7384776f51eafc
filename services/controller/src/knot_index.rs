//! `x.rem_euclid(n)` for a whole number of knots n, bit for bit as the standard library
//! computes it, without its `fmod` call.
//!
//! The solver locates every angle it tries among C_unc's knots, some hundreds a step, and
//! the encoder's angle is unwrapped, so the quotient grows with every turn. The `fmod`
//! linked here is a bit-serial software loop, and it was a fifth of the solve.
//!
//! Why the shortcut is exact, for |x| < 2^31 and a whole n in [1, 2^20]: rounding is
//! monotonic and whole numbers this small are exact, so q = trunc(fl(x / n)) is the true
//! quotient or one further from zero; q n is a whole number below 2^52 and so exact, and
//! r = x - q n is a multiple of ulp(x) within n of fmod's result, so it is exact too.
//! - x >= 0: r is fmod's result, or that minus n, which the final + n restores exactly.
//! - x < 0: r is fmod's result, to which the library adds n with rounding, or that plus n
//!   exactly, the same value since it is representable.
//! - fmod's zero carries the sign of x (the second case never yields 0: x would be an exact
//!   multiple of n, whose quotient is exact).

/// Largest |x| of the shortcut.
const SHORTCUT_LIMIT: f64 = 2_147_483_648.0;
/// Largest n of the shortcut.
pub(crate) const MAX_KNOTS: usize = 1 << 20;

/// `x.rem_euclid(n as f64)`, the same bits; `n` in `1..=MAX_KNOTS`.
#[inline]
pub(crate) fn rem_euclid_knots(x: f64, n: usize) -> f64 {
    debug_assert!((1..=MAX_KNOTS).contains(&n));
    let n = n as f64;
    // Also takes NaN and the infinities to the library.
    if !(x.abs() < SHORTCUT_LIMIT) {
        return x.rem_euclid(n);
    }
    let quotient = (x / n) as i64 as f64;
    let r = x - quotient * n;
    if r < 0.0 {
        r + n
    } else if r == 0.0 {
        0.0_f64.copysign(x)
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SplitMix64;

    fn assert_same(x: f64, n: usize) {
        let expected = x.rem_euclid(n as f64);
        let got = rem_euclid_knots(x, n);
        assert!(
            got.to_bits() == expected.to_bits() || (got.is_nan() && expected.is_nan()),
            "rem_euclid({x:e} = {:#x}, {n}): {got:e} ({:#x}) against the library's {expected:e} ({:#x})",
            x.to_bits(),
            got.to_bits(),
            expected.to_bits()
        );
    }

    #[test]
    fn matches_the_library_bit_for_bit() {
        let mut rng = SplitMix64::new(7);
        let lengths = [1, 2, 3, 7, 36, 72, 360, 1000, 4096, MAX_KNOTS];
        for _ in 0..200_000 {
            let n = lengths[(rng.next_u64() % lengths.len() as u64) as usize];
            // Uniform in magnitude over many octaves, both signs.
            let exponent = rng.range(-30.0, 33.0);
            let x = rng.range(-1.0, 1.0) * 2f64.powf(exponent);
            assert_same(x, n);
            // Near multiples of n, where the quotient's rounding decides.
            let k = (rng.next_u64() % 100_000) as f64 - 50_000.0;
            let multiple = k * n as f64;
            for ulps in -3i64..=3 {
                let near = f64::from_bits((multiple.to_bits() as i64 + ulps) as u64);
                assert_same(near, n);
            }
        }
    }

    #[test]
    fn matches_the_library_at_the_edges() {
        let specials = [
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            1.0,
            -1.0,
            SHORTCUT_LIMIT,
            -SHORTCUT_LIMIT,
            f64::from_bits(SHORTCUT_LIMIT.to_bits() - 1),
            -f64::from_bits(SHORTCUT_LIMIT.to_bits() - 1),
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for n in [1, 2, 72, 360, MAX_KNOTS] {
            for &x in &specials {
                assert_same(x, n);
            }
            for k in -4i32..=4 {
                let multiple = f64::from(k) * n as f64;
                assert_same(multiple, n);
                assert_same(multiple.next_up(), n);
                assert_same(multiple.next_down(), n);
            }
        }
    }
}
