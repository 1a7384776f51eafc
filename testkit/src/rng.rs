//! The tests' and benchmarks' random numbers: the simulator's deterministic generator
//! (the same seed gives the same stream on every machine), so the workspace has one.

use std::f64::consts::TAU;

pub use aeos_sim::SimRng as TestRng;

/// A direction uniform on the unit sphere, as `[x, y, z]`.
pub fn unit_vector(rng: &mut TestRng) -> [f64; 3] {
    let z = 2.0 * rng.uniform() - 1.0;
    let phi = TAU * rng.uniform();
    let s = (1.0 - z * z).sqrt();
    [s * phi.cos(), s * phi.sin(), z]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_vectors_are_unit_and_fill_the_sphere() {
        let mut rng = TestRng::new(3);
        let mut octants = [0u32; 8];
        for _ in 0..8000 {
            let [x, y, z] = unit_vector(&mut rng);
            assert!(((x * x + y * y + z * z).sqrt() - 1.0).abs() < 1e-12);
            octants[(x > 0.0) as usize | ((y > 0.0) as usize) << 1 | ((z > 0.0) as usize) << 2] +=
                1;
        }
        for n in octants {
            assert!((850..1150).contains(&n), "{octants:?}");
        }
    }
}
