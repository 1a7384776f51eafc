//! An incremental voxel hash map with k-nearest search.
//!
//! World-frame points are bucketed into cubic voxels of side `voxel_size`, keyed by their
//! integer voxel index `(floor(x/s), floor(y/s), floor(z/s))` in a std `HashMap`. Each voxel
//! holds at most `max_points_per_voxel` points; a new point closer than `min_point_spacing`
//! to a stored point of its voxel is skipped.
//!
//! The search is bound by cache misses, so the layout is for locality: the key's hash keeps
//! the 4x4x4 voxels of a block in adjacent table slots (a voxel and its neighbours mostly
//! share cache lines), the table holds only a key, a slot and a count, and the points of a
//! voxel sit inline in a slab of fixed-stride slots (one miss per voxel, no allocation per
//! voxel; freed slots are reused).
//!
//! Memory is bounded two ways: [`VoxelMap::remove_far`] drops voxels far from the vehicle,
//! and when creating a voxel would exceed `max_voxels`, the least recently updated 10 % of
//! the voxels are evicted in one batch (every voxel carries a unique, monotonically
//! increasing stamp that is refreshed whenever a point falls into it).
//!
//! [`VoxelMap::knn`] is exact: it visits every voxel that can hold a point within
//! `max_distance` of the query (the per-axis index range `floor((q-d)/s)..=floor((q+d)/s)`,
//! pruned by the distance from the query to each voxel's box), and writes the k nearest
//! into a caller-provided buffer without allocating once that buffer has capacity `k`.

use glam::DVec3;
use std::collections::hash_map::Entry;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hash, Hasher};

/// Configuration of a [`VoxelMap`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoxelMapConfig {
    /// Side of a cubic voxel, m (default 0.5). Must be finite and > 0.
    pub voxel_size: f64,
    /// Most points kept per voxel (default 20).
    pub max_points_per_voxel: usize,
    /// Most voxels kept (default 500 000); bounds memory.
    pub max_voxels: usize,
    /// A new point closer than this, m, to a stored point of its voxel is skipped
    /// (default 0.1; 0 disables the check).
    pub min_point_spacing: f64,
}

impl Default for VoxelMapConfig {
    fn default() -> Self {
        Self {
            voxel_size: 0.5,
            max_points_per_voxel: 20,
            max_voxels: 500_000,
            min_point_spacing: 0.1,
        }
    }
}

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
struct VoxelKey(i32, i32, i32);

impl VoxelKey {
    /// A mix of the key's 4x4x4 block in the high bits and the voxel's place in its block
    /// in the low 6: the table's slot is the hash's low bits, so the voxels of a block land
    /// side by side, and the control tag (the top 7 bits) is still well mixed.
    #[inline]
    fn spatial_hash(self) -> u64 {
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
struct KeyHasher(u64);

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

/// A stored voxel: where its points are and how many.
#[derive(Debug, Clone, Copy)]
struct Voxel {
    slot: u32,
    len: u32,
}

/// Voxels' point storage: fixed-stride slots in chunks (growing never moves points), freed
/// slots reused, and each slot's LRU stamp. A voxel allowed more points than the stride
/// keeps the rest in a per-slot overflow vector.
#[derive(Debug, Clone)]
struct Slots {
    stride: usize,
    chunks: Vec<Box<[DVec3]>>,
    /// Value of the map's update counter when a point last fell into the slot's voxel.
    stamps: Vec<u64>,
    free: Vec<u32>,
    overflow: Vec<Vec<DVec3>>,
    spills: bool,
}

/// Slots per chunk of [`Slots`].
const CHUNK_SLOTS: usize = 1024;

impl Slots {
    fn new(stride: usize, spills: bool) -> Self {
        Self {
            stride,
            chunks: Vec::new(),
            stamps: Vec::new(),
            free: Vec::new(),
            overflow: Vec::new(),
            spills,
        }
    }

    fn allocate(&mut self, stamp: u64) -> u32 {
        if let Some(slot) = self.free.pop() {
            self.stamps[slot as usize] = stamp;
            return slot;
        }
        let slot = self.stamps.len();
        if slot % CHUNK_SLOTS == 0 {
            self.chunks
                .push(vec![DVec3::ZERO; CHUNK_SLOTS * self.stride].into_boxed_slice());
        }
        self.stamps.push(stamp);
        if self.spills {
            self.overflow.push(Vec::new());
        }
        slot as u32
    }

    fn release(&mut self, slot: u32) {
        if self.spills {
            self.overflow[slot as usize].clear();
        }
        self.free.push(slot);
    }

    fn clear(&mut self) {
        self.free.clear();
        self.free.extend((0..self.stamps.len() as u32).rev());
        for o in &mut self.overflow {
            o.clear();
        }
    }

    #[inline]
    fn inline_points(&self, voxel: Voxel) -> &[DVec3] {
        let slot = voxel.slot as usize;
        let start = (slot % CHUNK_SLOTS) * self.stride;
        let len = (voxel.len as usize).min(self.stride);
        &self.chunks[slot / CHUNK_SLOTS][start..start + len]
    }

    /// Asks the cache for a voxel's inline points, to be read soon.
    #[inline]
    fn prefetch(&self, voxel: Voxel) {
        let points = self.inline_points(voxel);
        let bytes = std::mem::size_of_val(points);
        let start = points.as_ptr().cast::<u8>();
        for offset in (0..bytes).step_by(64) {
            prefetch_line(start.wrapping_add(offset));
        }
    }

    #[inline]
    fn overflow_points(&self, voxel: Voxel) -> &[DVec3] {
        if voxel.len as usize > self.stride {
            &self.overflow[voxel.slot as usize]
        } else {
            &[]
        }
    }

    fn push(&mut self, voxel: Voxel, p: DVec3) {
        let slot = voxel.slot as usize;
        let at = voxel.len as usize;
        if at < self.stride {
            self.chunks[slot / CHUNK_SLOTS][(slot % CHUNK_SLOTS) * self.stride + at] = p;
        } else {
            self.overflow[slot].push(p);
        }
    }
}

/// Incremental voxel hash map (iVox-style) with bounded memory and exact k-nearest search.
#[derive(Debug, Clone)]
pub struct VoxelMap {
    config: VoxelMapConfig,
    inv_voxel_size: f64,
    voxels: HashMap<VoxelKey, Voxel, BuildHasherDefault<KeyHasher>>,
    slots: Slots,
    point_count: usize,
    /// Monotonic update counter; every touch of a voxel takes a fresh value.
    clock: u64,
    /// Reused buffer for eviction.
    stamp_scratch: Vec<u64>,
}

/// Most point slots reserved per voxel (a larger `max_points_per_voxel` keeps the rest in
/// a vector that grows on demand).
const MAX_RESERVED_POINTS: usize = 128;

/// Largest table we preallocate up front, whatever `max_voxels` says: a table sized for
/// the most voxels spreads the used ones over many more pages and cache lines (a search
/// costs twice as much in a 500 000-voxel table), so a big map grows the table instead.
const MAX_PREALLOCATED_VOXELS: usize = 1 << 16;

impl VoxelMap {
    /// Creates an empty map, preallocating the hash table for `max_voxels` voxels (at most
    /// 65 536; a bigger map grows the table).
    ///
    /// # Panics
    /// If `voxel_size` is not finite and positive.
    pub fn new(config: VoxelMapConfig) -> Self {
        assert!(
            config.voxel_size.is_finite() && config.voxel_size > 0.0,
            "VoxelMapConfig::voxel_size must be finite and > 0, got {}",
            config.voxel_size
        );
        let capacity = config.max_voxels.min(MAX_PREALLOCATED_VOXELS);
        let stride = config.max_points_per_voxel.clamp(1, MAX_RESERVED_POINTS);
        Self {
            config,
            inv_voxel_size: 1.0 / config.voxel_size,
            voxels: HashMap::with_capacity_and_hasher(capacity, Default::default()),
            slots: Slots::new(stride, config.max_points_per_voxel > stride),
            point_count: 0,
            clock: 0,
            stamp_scratch: Vec::new(),
        }
    }

    /// The configuration this map was built with.
    pub fn config(&self) -> &VoxelMapConfig {
        &self.config
    }

    #[inline]
    fn coord(&self, v: f64) -> i32 {
        let scaled = v * self.inv_voxel_size;
        // `as` saturates; baseline x86-64 has no floor instruction, so round by hand.
        let t = scaled as i32;
        if (t as f64) > scaled {
            t.saturating_sub(1)
        } else {
            t
        }
    }

    #[inline]
    fn key_of(&self, p: DVec3) -> VoxelKey {
        VoxelKey(self.coord(p.x), self.coord(p.y), self.coord(p.z))
    }

    #[inline]
    fn centre_of(&self, key: VoxelKey) -> DVec3 {
        let s = self.config.voxel_size;
        DVec3::new(
            (f64::from(key.0) + 0.5) * s,
            (f64::from(key.1) + 0.5) * s,
            (f64::from(key.2) + 0.5) * s,
        )
    }

    /// The points of a stored voxel, inline first.
    #[inline]
    fn points_of(&self, voxel: Voxel) -> impl Iterator<Item = &DVec3> {
        self.slots
            .inline_points(voxel)
            .iter()
            .chain(self.slots.overflow_points(voxel))
    }

    #[inline]
    fn push_candidates_of(
        &self,
        voxel: Voxel,
        query: DVec3,
        k: usize,
        max_d2: f64,
        out: &mut Vec<(f64, DVec3)>,
    ) {
        push_candidates(self.slots.inline_points(voxel), query, k, max_d2, out);
        push_candidates(self.slots.overflow_points(voxel), query, k, max_d2, out);
    }

    /// Inserts world-frame points; returns how many were stored. NaN/inf points are
    /// ignored; a point is skipped when its voxel is full or it lies closer than
    /// `min_point_spacing` to a stored point of its voxel. Any point that falls into an
    /// existing voxel (stored or not) refreshes that voxel's LRU stamp.
    pub fn insert(&mut self, points: &[DVec3]) -> usize {
        let max_pts = self.config.max_points_per_voxel;
        if max_pts == 0 || self.config.max_voxels == 0 {
            return 0;
        }
        let spacing = self.config.min_point_spacing;
        let spacing2 = if spacing > 0.0 {
            spacing * spacing
        } else {
            0.0
        };
        let mut stored = 0;
        for (i, &p) in points.iter().enumerate() {
            if !p.is_finite() {
                continue;
            }
            if let Some(&next) = points.get(i + 2) {
                self.prefetch_voxel(next);
            }
            let key = self.key_of(p);
            self.clock += 1;
            let stamp = self.clock;
            if self.voxels.len() >= self.config.max_voxels && !self.voxels.contains_key(&key) {
                self.evict_lru();
            }
            match self.voxels.entry(key) {
                Entry::Occupied(mut entry) => {
                    let voxel = entry.get_mut();
                    let slots = &mut self.slots;
                    slots.stamps[voxel.slot as usize] = stamp;
                    if voxel.len as usize >= max_pts
                        || spacing2 > 0.0
                            && slots
                                .inline_points(*voxel)
                                .iter()
                                .chain(slots.overflow_points(*voxel))
                                .any(|q| q.distance_squared(p) < spacing2)
                    {
                        continue;
                    }
                    slots.push(*voxel, p);
                    voxel.len += 1;
                }
                Entry::Vacant(entry) => {
                    let slot = self.slots.allocate(stamp);
                    self.slots.push(Voxel { slot, len: 0 }, p);
                    entry.insert(Voxel { slot, len: 1 });
                }
            }
            self.point_count += 1;
            stored += 1;
        }
        stored
    }

    /// Brings the voxel of `p`, if stored, into the cache.
    #[inline]
    fn prefetch_voxel(&self, p: DVec3) {
        if p.is_finite() {
            if let Some(&v) = self.voxels.get(&self.key_of(p)) {
                self.slots.prefetch(v);
            }
        }
    }

    /// Evicts the least recently updated 10 % of voxels (at least one).
    fn evict_lru(&mut self) {
        let n = self.voxels.len();
        if n == 0 {
            return;
        }
        let n_evict = (n / 10).max(1);
        self.stamp_scratch.clear();
        let stamps = &self.slots.stamps;
        self.stamp_scratch
            .extend(self.voxels.values().map(|v| stamps[v.slot as usize]));
        let (_, &mut threshold, _) = self.stamp_scratch.select_nth_unstable(n_evict - 1);
        // Stamps are unique, so this removes exactly `n_evict` voxels.
        let mut removed_points = 0;
        let slots = &mut self.slots;
        self.voxels.retain(|_, v| {
            if slots.stamps[v.slot as usize] <= threshold {
                removed_points += v.len as usize;
                slots.release(v.slot);
                false
            } else {
                true
            }
        });
        self.point_count -= removed_points;
        tracing::trace!(evicted = n_evict, "voxel map LRU eviction");
    }

    /// The k nearest stored points to `query` within `max_distance` (inclusive), written
    /// into `out` as `(squared distance, point)` sorted by increasing distance. `out` is
    /// cleared first; nothing is allocated once `out` has capacity `k`. The search is
    /// exact for any `max_distance` (every voxel that can hold a point in range is
    /// visited; when that range has more cells than the map has voxels, the map is
    /// scanned instead).
    pub fn knn(&self, query: DVec3, k: usize, max_distance: f64, out: &mut Vec<(f64, DVec3)>) {
        out.clear();
        if k == 0 || !query.is_finite() || !(max_distance >= 0.0) || self.voxels.is_empty() {
            return;
        }
        let max_d2 = max_distance * max_distance;
        let lo = (
            self.coord(query.x - max_distance),
            self.coord(query.y - max_distance),
            self.coord(query.z - max_distance),
        );
        let hi = (
            self.coord(query.x + max_distance),
            self.coord(query.y + max_distance),
            self.coord(query.z + max_distance),
        );
        let span = |a: i32, b: i32| (i64::from(b) - i64::from(a) + 1) as u128;
        let cells = span(lo.0, hi.0) * span(lo.1, hi.1) * span(lo.2, hi.2);

        if cells > self.voxels.len() as u128 {
            for &voxel in self.voxels.values() {
                self.push_candidates_of(voxel, query, k, max_d2, out);
            }
            return;
        }

        let s = self.config.voxel_size;
        // Per-axis squared distance from the query to slab `i`, minus a small slack so that
        // rounding in `floor(p/s)` can never prune a voxel that holds an in-range point.
        let axis_gap = |q: f64, i: i32| -> f64 {
            let a = f64::from(i) * s;
            let b = a + s;
            let g = if q < a {
                a - q
            } else if q > b {
                q - b
            } else {
                0.0
            };
            let g = (g - 1e-9 * (1.0 + q.abs())).max(0.0);
            g * g
        };
        let centre = self.key_of(query);
        // Visit the query's own voxel first so the bound tightens early.
        if let Some(&v) = self.voxels.get(&centre) {
            self.push_candidates_of(v, query, k, max_d2, out);
        }
        for ix in lo.0..=hi.0 {
            let gx = axis_gap(query.x, ix);
            if gx > bound(out, k, max_d2) {
                continue;
            }
            for iy in lo.1..=hi.1 {
                let gxy = gx + axis_gap(query.y, iy);
                if gxy > bound(out, k, max_d2) {
                    continue;
                }
                for iz in lo.2..=hi.2 {
                    let key = VoxelKey(ix, iy, iz);
                    if key == centre {
                        continue;
                    }
                    let g = gxy + axis_gap(query.z, iz);
                    if g > bound(out, k, max_d2) {
                        continue;
                    }
                    if let Some(&v) = self.voxels.get(&key) {
                        self.push_candidates_of(v, query, k, max_d2, out);
                    }
                }
            }
        }
    }

    /// The voxels [`VoxelMap::knn_nearby`] visits for `query`: its own and its six face
    /// neighbours.
    #[inline]
    fn nearby(&self, query: DVec3) -> [VoxelKey; 7] {
        let VoxelKey(x, y, z) = self.key_of(query);
        [
            VoxelKey(x, y, z),
            VoxelKey(x - 1, y, z),
            VoxelKey(x + 1, y, z),
            VoxelKey(x, y - 1, z),
            VoxelKey(x, y + 1, z),
            VoxelKey(x, y, z - 1),
            VoxelKey(x, y, z + 1),
        ]
    }

    /// Brings what [`VoxelMap::knn_nearby`] will read for `query` into the cache, so that a
    /// caller can overlap the next query's memory latency with this one's work.
    #[inline]
    pub fn prefetch_nearby(&self, query: DVec3) {
        if !query.is_finite() {
            return;
        }
        for key in self.nearby(query) {
            if let Some(&v) = self.voxels.get(&key) {
                self.slots.prefetch(v);
            }
        }
    }

    /// Approximate k-nearest search in the query's voxel and its six face neighbours only
    /// (iVox's "nearby-7"): what the update's plane fit uses, since a 27- or 125-voxel
    /// exact search costs several times more in hash lookups and cache misses. Results are
    /// sorted like [`VoxelMap::knn`]'s and are a subset of what it would visit.
    pub fn knn_nearby(
        &self,
        query: DVec3,
        k: usize,
        max_distance: f64,
        out: &mut Vec<(f64, DVec3)>,
    ) {
        out.clear();
        if k == 0 || !query.is_finite() || !(max_distance >= 0.0) {
            return;
        }
        let max_d2 = max_distance * max_distance;
        // All lookups first, then the points, so that their cache misses overlap.
        let mut found = [None; 7];
        for (slot, key) in found.iter_mut().zip(self.nearby(query)) {
            *slot = self.voxels.get(&key).copied();
            if let Some(v) = *slot {
                self.slots.prefetch(v);
            }
        }
        for v in found.into_iter().flatten() {
            self.push_candidates_of(v, query, k, max_d2, out);
        }
    }

    /// Removes every voxel whose centre is farther than `radius` from `center`; returns
    /// how many voxels were removed.
    pub fn remove_far(&mut self, center: DVec3, radius: f64) -> usize {
        let r2 = radius * radius;
        let before = self.voxels.len();
        let mut removed_points = 0;
        let s = self.config.voxel_size;
        let slots = &mut self.slots;
        self.voxels.retain(|&key, v| {
            let c = DVec3::new(
                (f64::from(key.0) + 0.5) * s,
                (f64::from(key.1) + 0.5) * s,
                (f64::from(key.2) + 0.5) * s,
            );
            // `!(d2 <= r2)` also removes everything for a NaN centre/radius.
            if !(c.distance_squared(center) <= r2) {
                removed_points += v.len as usize;
                slots.release(v.slot);
                false
            } else {
                true
            }
        });
        self.point_count -= removed_points;
        before - self.voxels.len()
    }

    /// Number of voxels stored.
    pub fn voxel_count(&self) -> usize {
        self.voxels.len()
    }

    /// Number of points stored.
    pub fn point_count(&self) -> usize {
        self.point_count
    }

    /// Every stored point, in no particular order (for visualisation and tests).
    pub fn points(&self) -> impl Iterator<Item = DVec3> + '_ {
        self.voxels
            .values()
            .flat_map(|&v| self.points_of(v).copied())
    }

    /// Centre of the voxel that holds `p`, and whether that voxel is stored.
    pub fn voxel_centre(&self, p: DVec3) -> (DVec3, bool) {
        let key = self.key_of(p);
        (self.centre_of(key), self.voxels.contains_key(&key))
    }

    /// Removes everything (keeps the table's and the slots' allocations).
    pub fn clear(&mut self) {
        self.voxels.clear();
        self.slots.clear();
        self.point_count = 0;
    }
}

/// A hint to load the cache line at `p` (nothing on other targets).
#[inline(always)]
fn prefetch_line(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetching has no effect on memory and does not fault on any address.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Current pruning bound: the k-th best squared distance, or `max_d2` while fewer than k.
#[inline]
fn bound(out: &[(f64, DVec3)], k: usize, max_d2: f64) -> f64 {
    if out.len() >= k {
        out[out.len() - 1].0
    } else {
        max_d2
    }
}

/// Inserts the in-range points of `points` into the sorted, length-≤k list `out`.
#[inline]
fn push_candidates(
    points: &[DVec3],
    query: DVec3,
    k: usize,
    max_d2: f64,
    out: &mut Vec<(f64, DVec3)>,
) {
    for &p in points {
        let d2 = p.distance_squared(query);
        if d2 > max_d2 {
            continue;
        }
        if out.len() >= k {
            if d2 >= out[k - 1].0 {
                continue;
            }
            out.pop();
        }
        let pos = out.partition_point(|e| e.0 <= d2);
        out.insert(pos, (d2, p));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// xorshift64* for deterministic tests.
    struct Rng(u64);
    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
        }
        fn vec(&mut self, lo: f64, hi: f64) -> DVec3 {
            DVec3::new(
                self.uniform(lo, hi),
                self.uniform(lo, hi),
                self.uniform(lo, hi),
            )
        }
    }

    fn unbounded(voxel_size: f64) -> VoxelMapConfig {
        VoxelMapConfig {
            voxel_size,
            max_points_per_voxel: 1_000_000,
            max_voxels: 200_000,
            min_point_spacing: 0.0,
        }
    }

    fn brute(points: &[DVec3], q: DVec3, k: usize, max_d: f64) -> Vec<(f64, DVec3)> {
        let mut all: Vec<(f64, DVec3)> = points
            .iter()
            .map(|&p| (p.distance_squared(q), p))
            .filter(|e| e.0 <= max_d * max_d)
            .collect();
        all.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
        all.truncate(k);
        all
    }

    fn assert_knn_matches(map: &VoxelMap, stored: &[DVec3], q: DVec3, k: usize, max_d: f64) {
        let mut out = Vec::with_capacity(k);
        map.knn(q, k, max_d, &mut out);
        let want = brute(stored, q, k, max_d);
        assert_eq!(out.len(), want.len(), "q={q:?} k={k} max_d={max_d}");
        for (a, b) in out.iter().zip(&want) {
            assert_eq!(a.0, b.0, "q={q:?} k={k} max_d={max_d}");
        }
        for w in out.windows(2) {
            assert!(w[0].0 <= w[1].0);
        }
        for (d2, p) in &out {
            assert_eq!(*d2, p.distance_squared(q));
        }
    }

    #[test]
    fn voxel_map_knn_equals_brute_force_seeded() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for trial in 0..20 {
            let s = [0.5, 0.3, 1.0, 0.25][trial % 4];
            let mut map = VoxelMap::new(unbounded(s));
            let n = 200 + (rng.next_u64() % 1500) as usize;
            let pts: Vec<DVec3> = (0..n).map(|_| rng.vec(-4.0, 4.0)).collect();
            assert_eq!(map.insert(&pts), n);
            assert_eq!(map.point_count(), n);
            for qi in 0..200 {
                let mut q = rng.vec(-5.0, 5.0);
                if qi % 2 == 0 {
                    // Snap one or more axes onto (or just beside) a voxel border.
                    let eps = [0.0, 1e-12, -1e-12, 1e-6, -1e-6][qi % 5];
                    q.x = (q.x / s).round() * s + eps;
                    if qi % 4 == 0 {
                        q.y = (q.y / s).round() * s - eps;
                        q.z = (q.z / s).round() * s + eps;
                    }
                }
                let k = 1 + (rng.next_u64() % 10) as usize;
                let max_d = [0.1, s * 0.5, s, 1.3 * s, 2.7 * s, 1e9, f64::INFINITY][qi % 7];
                assert_knn_matches(&map, &pts, q, k, max_d);
            }
        }
    }

    #[test]
    fn voxel_map_knn_matches_stored_points_with_spacing_and_caps() {
        let mut rng = Rng(42);
        let mut map = VoxelMap::new(VoxelMapConfig {
            max_points_per_voxel: 5,
            ..VoxelMapConfig::default()
        });
        let pts: Vec<DVec3> = (0..5000).map(|_| rng.vec(-3.0, 3.0)).collect();
        let n = map.insert(&pts);
        assert!(n < 5000);
        let stored: Vec<DVec3> = map.points().collect();
        assert_eq!(stored.len(), n);
        assert_eq!(map.point_count(), n);
        for _ in 0..500 {
            let q = rng.vec(-3.5, 3.5);
            assert_knn_matches(&map, &stored, q, 5, 0.8);
            assert_knn_matches(&map, &stored, q, 3, 2.0);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn voxel_map_knn_equals_brute_force_prop(
            pts in prop::collection::vec((-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0), 1..300),
            qs in prop::collection::vec((-3.5f64..3.5, -3.5f64..3.5, -3.5f64..3.5), 1..20),
            k in 1usize..8,
            max_d in 0.05f64..3.0,
            s in 0.2f64..1.5,
        ) {
            let pts: Vec<DVec3> = pts.into_iter().map(|(x, y, z)| DVec3::new(x, y, z)).collect();
            let mut map = VoxelMap::new(unbounded(s));
            prop_assert_eq!(map.insert(&pts), pts.len());
            for (x, y, z) in qs {
                let q = DVec3::new(x, y, z);
                let mut out = Vec::with_capacity(k);
                map.knn(q, k, max_d, &mut out);
                let want = brute(&pts, q, k, max_d);
                prop_assert_eq!(out.len(), want.len());
                for (a, b) in out.iter().zip(&want) {
                    prop_assert_eq!(a.0, b.0);
                }
            }
        }
    }

    #[test]
    fn voxel_map_knn_does_not_allocate_with_capacity() {
        let mut rng = Rng(7);
        let mut map = VoxelMap::new(VoxelMapConfig::default());
        let pts: Vec<DVec3> = (0..3000).map(|_| rng.vec(-2.0, 2.0)).collect();
        map.insert(&pts);
        let mut out = Vec::with_capacity(5);
        let ptr = out.as_ptr();
        for _ in 0..200 {
            map.knn(rng.vec(-2.0, 2.0), 5, 1.0, &mut out);
            assert!(out.len() <= 5);
            assert_eq!(out.capacity(), 5);
            assert_eq!(out.as_ptr(), ptr);
        }
        // Edge cases: k = 0, empty result, NaN query.
        map.knn(DVec3::ZERO, 0, 1.0, &mut out);
        assert!(out.is_empty());
        map.knn(DVec3::splat(100.0), 5, 1.0, &mut out);
        assert!(out.is_empty());
        map.knn(DVec3::new(f64::NAN, 0.0, 0.0), 5, 1.0, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn voxel_map_respects_max_points_and_spacing() {
        let cfg = VoxelMapConfig {
            voxel_size: 1.0,
            max_points_per_voxel: 7,
            max_voxels: 1000,
            min_point_spacing: 0.1,
        };
        // Well-spaced points all in voxel (0,0,0): only 7 are kept.
        let mut map = VoxelMap::new(cfg);
        let grid: Vec<DVec3> = (0..4)
            .flat_map(|i| {
                (0..4).map(move |j| DVec3::new(0.1 + 0.25 * i as f64, 0.1 + 0.25 * j as f64, 0.5))
            })
            .collect();
        assert_eq!(map.insert(&grid), 7);
        assert_eq!(map.point_count(), 7);
        assert_eq!(map.voxel_count(), 1);

        // Dense line: spacing rule limits the stored points, and all stored pairs in a
        // voxel are at least min_point_spacing apart.
        let mut map = VoxelMap::new(VoxelMapConfig {
            max_points_per_voxel: 100,
            ..cfg
        });
        let line: Vec<DVec3> = (0..1000)
            .map(|i| DVec3::new(0.001 * i as f64, 0.5, 0.5))
            .collect();
        let n = map.insert(&line);
        // Greedy along a line with step 0.001 keeps one point every 0.1 m: x = 0, 0.1, ...
        assert!((9..=11).contains(&n), "stored {n}");
        for &v in map.voxels.values() {
            let points: Vec<DVec3> = map.points_of(v).copied().collect();
            for (i, a) in points.iter().enumerate() {
                for b in &points[i + 1..] {
                    assert!(a.distance(*b) >= 0.1 - 1e-12);
                }
            }
        }
        // Re-inserting the same points stores nothing.
        assert_eq!(map.insert(&line), 0);
        // Room is reserved once per voxel.
        assert_eq!(map.slots.stride, 100);
    }

    #[test]
    fn voxel_map_ignores_non_finite_points() {
        let mut map = VoxelMap::new(VoxelMapConfig::default());
        let pts = [
            DVec3::new(f64::NAN, 0.0, 0.0),
            DVec3::new(0.0, f64::INFINITY, 0.0),
            DVec3::new(0.0, 0.0, f64::NEG_INFINITY),
            DVec3::splat(f64::NAN),
            DVec3::new(1.0, 2.0, 3.0),
        ];
        assert_eq!(map.insert(&pts), 1);
        assert_eq!(map.point_count(), 1);
        assert_eq!(map.voxel_count(), 1);
        assert!(map.points().all(|p| p.is_finite()));
    }

    #[test]
    fn voxel_map_remove_far_removes_exactly_far_voxels() {
        let mut rng = Rng(1234);
        let s = 0.5;
        let mut map = VoxelMap::new(unbounded(s));
        let pts: Vec<DVec3> = (0..20_000).map(|_| rng.vec(-10.0, 10.0)).collect();
        map.insert(&pts);
        let center = DVec3::new(1.3, -2.2, 0.7);
        let radius = 6.0;
        let keys_before: Vec<VoxelKey> = map.voxels.keys().copied().collect();
        let expected_far: Vec<VoxelKey> = keys_before
            .iter()
            .copied()
            .filter(|&k| map.centre_of(k).distance(center) > radius)
            .collect();
        assert!(!expected_far.is_empty() && expected_far.len() < keys_before.len());
        let removed = map.remove_far(center, radius);
        assert_eq!(removed, expected_far.len());
        assert_eq!(map.voxel_count(), keys_before.len() - removed);
        for k in &expected_far {
            assert!(!map.voxels.contains_key(k));
        }
        for k in map.voxels.keys() {
            assert!(map.centre_of(*k).distance(center) <= radius);
        }
        let counted: usize = map.voxels.values().map(|&v| map.points_of(v).count()).sum();
        assert_eq!(map.point_count(), counted);
        // Idempotent.
        assert_eq!(map.remove_far(center, radius), 0);
    }

    #[test]
    fn voxel_map_lru_eviction_keeps_recent_voxels() {
        let max_voxels = 100;
        let mut map = VoxelMap::new(VoxelMapConfig {
            voxel_size: 1.0,
            max_points_per_voxel: 4,
            max_voxels,
            min_point_spacing: 0.0,
        });
        let p = |i: i32| DVec3::new(f64::from(i) + 0.5, 0.5, 0.5);
        // Voxels 0..100, created in order.
        for i in 0..100 {
            assert_eq!(map.insert(&[p(i)]), 1);
        }
        assert_eq!(map.voxel_count(), 100);
        // Update voxels 0..50 again: now 50..100 are the least recently updated.
        for i in 0..50 {
            map.insert(&[p(i) + DVec3::splat(0.1)]);
        }
        // Create 30 new voxels: each creation beyond the limit evicts a batch of 10 %.
        for i in 1000..1030 {
            map.insert(&[p(i)]);
            assert!(map.voxel_count() <= max_voxels);
        }
        assert!(map.voxel_count() <= max_voxels);
        let has = |i: i32| map.voxel_centre(p(i)).1;
        // All recently updated and all new voxels survive.
        for i in (0..50).chain(1000..1030) {
            assert!(has(i), "voxel {i} evicted");
        }
        // Evictions removed the oldest voxels first: the survivors among 50..100 form a
        // suffix (the newest of them).
        // (Three batches of 10 were evicted: voxels 50..80.)
        let survivors: Vec<i32> = (50..100).filter(|&i| has(i)).collect();
        assert_eq!(survivors, (80..100).collect::<Vec<_>>());
        assert_eq!(map.voxel_count(), 50 + 20 + 30);
        let counted: usize = map.voxels.values().map(|&v| map.points_of(v).count()).sum();
        assert_eq!(map.point_count(), counted);

        // Long run: the bound always holds.
        let mut rng = Rng(99);
        for _ in 0..50 {
            let pts: Vec<DVec3> = (0..200).map(|_| rng.vec(-50.0, 50.0)).collect();
            map.insert(&pts);
            assert!(map.voxel_count() <= max_voxels);
        }
    }

    #[test]
    fn voxel_map_default_config() {
        let c = VoxelMapConfig::default();
        assert_eq!(c.voxel_size, 0.5);
        assert_eq!(c.max_points_per_voxel, 20);
        assert_eq!(c.max_voxels, 500_000);
        assert_eq!(c.min_point_spacing, 0.1);
    }
}
