//! Hashing for the voxel table: the public FxHash-style hasher for small integer keys, and
//! the voxel key whose hash keeps the 4x4x4 voxels of a block in adjacent table slots.

use std::hash::{BuildHasherDefault, Hash, Hasher};

/// FxHash-style hasher (rotate, xor, multiply) for small integer keys.
#[derive(Default, Clone, Copy)]
pub struct FxHasher {
    hash: u64,
}

const FX_SEED: u64 = 0x51_7c_c1_b7_27_22_0a_95;

impl FxHasher {
    #[inline]
    fn add(&mut self, word: u64) {
        self.hash = (self.hash.rotate_left(5) ^ word).wrapping_mul(FX_SEED);
    }
}

impl Hasher for FxHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut buf = [0u8; 8];
            buf[..chunk.len()].copy_from_slice(chunk);
            self.add(u64::from_le_bytes(buf));
        }
    }
    #[inline]
    fn write_u32(&mut self, i: u32) {
        self.add(u64::from(i));
    }
    #[inline]
    fn write_i32(&mut self, i: i32) {
        self.add(u64::from(i as u32));
    }
    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.add(i);
    }
    #[inline]
    fn write_i64(&mut self, i: i64) {
        self.add(i as u64);
    }
    #[inline]
    fn write_usize(&mut self, i: usize) {
        self.add(i as u64);
    }
    #[inline]
    fn finish(&self) -> u64 {
        self.hash
    }
}

/// The map's fast hasher for small integer keys, also for other voxel grids.
pub type FxBuildHasher = BuildHasherDefault<FxHasher>;

/// Integer voxel index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct VoxelKey(pub(super) i32, pub(super) i32, pub(super) i32);

impl VoxelKey {
    /// A mix of the key's 4x4x4 block in the high bits and the voxel's place in its block
    /// in the low 6: the table's slot is the hash's low bits, so the voxels of a block land
    /// side by side, and the control tag (the top 7 bits) is still well mixed.
    #[inline]
    pub(super) fn spatial_hash(self) -> u64 {
        let block = |v: i32| u64::from((v >> 2) as u32 & 0x1f_ffff);
        let within = |v: i32| u64::from(v as u32 & 3);
        let packed = block(self.0) | block(self.1) << 21 | block(self.2) << 42;
        let mut h = packed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        h ^= h >> 29;
        h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h ^= h >> 32;
        (h << 6) | within(self.0) | within(self.1) << 2 | within(self.2) << 4
    }
}

impl Hash for VoxelKey {
    #[inline]
    fn hash<H: Hasher>(&self, state: &mut H) {
        state.write_u64(self.spatial_hash());
    }
}

/// Passes a [`VoxelKey`]'s own hash through.
#[derive(Default, Clone, Copy)]
pub(super) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        let mut fx = FxHasher { hash: self.0 };
        fx.write(bytes);
        self.0 = fx.hash;
    }
    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.0 = i;
    }
    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
}
