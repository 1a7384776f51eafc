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
//!
//! The jobs are split by file: this one holds the map, its configuration and its updates;
//! [`hash`] the hashers and voxel keys, [`slab`] the point storage, [`knn`] the searches.

use glam::DVec3;
use std::collections::hash_map::Entry;
use std::collections::HashMap;
use std::hash::BuildHasherDefault;

mod hash;
mod knn;
mod slab;
#[cfg(test)]
mod test_support;

pub use hash::{FxBuildHasher, FxHasher};

use hash::{KeyHasher, VoxelKey};
use slab::{Slots, Voxel};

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

#[cfg(test)]
mod tests {
    use super::test_support::{unbounded, Rng};
    use super::*;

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
