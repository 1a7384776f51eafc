//! Fixtures shared by the voxel map's tests.

use glam::DVec3;

use super::VoxelMapConfig;

/// xorshift64* for deterministic tests.
pub(super) struct Rng(pub(super) u64);
impl Rng {
    pub(super) fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    pub(super) fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    pub(super) fn vec(&mut self, lo: f64, hi: f64) -> DVec3 {
        DVec3::new(
            self.uniform(lo, hi),
            self.uniform(lo, hi),
            self.uniform(lo, hi),
        )
    }
}

pub(super) fn unbounded(voxel_size: f64) -> VoxelMapConfig {
    VoxelMapConfig {
        voxel_size,
        max_points_per_voxel: 1_000_000,
        max_voxels: 200_000,
        min_point_spacing: 0.0,
    }
}
