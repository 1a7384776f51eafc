//! One deterministic random generator for tests and benchmarks.

use std::f64::consts::TAU;

/// SplitMix64: the same seed gives the same stream on every machine and every build. For
/// tests and benchmarks only; the shipped code has its own generators (`aeos_sim::SimRng`,
/// `aeos_controller::SplitMix64`), whose streams outputs depend on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TestRng(u64);

impl TestRng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(f64::MIN_POSITIVE);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }

    /// A direction uniform on the unit sphere, as `[x, y, z]`.
    pub fn unit_vector(&mut self) -> [f64; 3] {
        let z = 2.0 * self.uniform() - 1.0;
        let phi = TAU * self.uniform();
        let s = (1.0 - z * z).sqrt();
        [s * phi.cos(), s * phi.sin(), z]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream() {
        let (mut a, mut b) = (TestRng::new(7), TestRng::new(7));
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        assert_ne!(TestRng::new(7).next_u64(), TestRng::new(8).next_u64());
    }

    #[test]
    fn uniform_is_in_range_and_normal_has_unit_variance() {
        let mut rng = TestRng::new(1);
        let n = 20_000;
        let mut sum_sq = 0.0;
        for _ in 0..n {
            let u = rng.uniform();
            assert!((0.0..1.0).contains(&u));
            sum_sq += rng.normal().powi(2);
        }
        let var = sum_sq / n as f64;
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }
}
