//! Nearest-neighbour search in a [`VoxelMap`]: the exact k-nearest search over every voxel
//! in range, pruned by each voxel's distance, and the approximate search in the query's
//! voxel and its six face neighbours.

use glam::DVec3;

use super::hash::VoxelKey;
use super::slab::Voxel;
use super::VoxelMap;

impl VoxelMap {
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
    use super::super::test_support::{unbounded, Rng};
    use super::super::VoxelMapConfig;
    use super::*;
    use proptest::prelude::*;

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
}
