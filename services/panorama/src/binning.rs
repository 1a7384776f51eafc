//! The builder's fused pass over the local map: each world point is moved to the body,
//! turned into its spherical coordinates and binned into both grids at once, keeping per
//! pixel only a 64-bit key of its nearest point. It equals [`SphericalPoints`] followed by
//! [`project`] on each grid, without their per-point arrays.
//!
//! [`SphericalPoints`]: crate::SphericalPoints
//! [`project`]: crate::project

use crate::simd::multiversion;
use crate::spherical::spherical_of;
use crate::{BodyFromWorld, Grid, PixelPoints};

/// A pixel's key: the bits of its nearest point's squared range (high half) and that
/// point's index in the pass (low half). Non-negative floats order as their bits, so the
/// smallest key is the shortest range and, of equal ranges, the first point, the order
/// [`project`](crate::project) keeps. A pixel nothing fell in holds `EMPTY_KEY`; one only
/// skipped points fell in holds [`SKIPPED_BITS`] in its high half; both read as empty.
pub(crate) const EMPTY_KEY: u64 = u64::MAX;

/// The high half of the key of a point that is not projected (infinite squared range).
const SKIPPED_BITS: u32 = u32::MAX;

/// Points per batch: their keys and pixels are computed in a loop without branches (it
/// vectorises), then scattered.
const BATCH: usize = 256;

/// The squared range of a pixel's nearest point, if it has one.
#[inline(always)]
pub(crate) fn range_sq_of(key: u64) -> Option<f32> {
    let bits = (key >> 32) as u32;
    (bits != SKIPPED_BITS).then_some(f32::from_bits(bits))
}

/// The index (in the pass) of a pixel's nearest point; meaningful where
/// [`range_sq_of`] is `Some`.
#[inline(always)]
pub(crate) fn index_of(key: u64) -> u32 {
    key as u32
}

multiversion! {
    /// Bins `points_in_world`, seen from the body, into `keys_hi` ([`Grid::HI`]) and
    /// `keys_lo` ([`Grid::LO`]), lowering each pixel's key; the points get the indices
    /// `first_index..`. Returns the points binned (not skipped).
    pub(crate) fn bin_points(
        points_in_world: &[[f32; 3]],
        first_index: u32,
        body_from_world: &BodyFromWorld,
        min_range_sq: f32,
        keys_hi: &mut [u64],
        keys_lo: &mut [u64],
    ) -> usize {
        let body_from_world = *body_from_world;
        let mut range_bits = [0u32; BATCH];
        let mut pixels_hi = [0u32; BATCH];
        let mut pixels_lo = [0u32; BATCH];
        let mut binned = 0;
        let mut index = u64::from(first_index);
        for chunk in points_in_world.chunks(BATCH) {
            let outputs = range_bits.iter_mut().zip(&mut pixels_hi).zip(&mut pixels_lo);
            for (&point, ((bits, hi), lo)) in chunk.iter().zip(outputs) {
                let s = spherical_of(body_from_world.apply(point), min_range_sq);
                *bits = if s.range_sq < f32::INFINITY {
                    s.range_sq.to_bits()
                } else {
                    SKIPPED_BITS
                };
                *hi = Grid::HI.pixel_of(s.azimuth, s.polar);
                *lo = Grid::LO.pixel_of(s.azimuth, s.polar);
            }
            let batch = range_bits[..chunk.len()].iter().zip(&pixels_hi).zip(&pixels_lo);
            for ((&bits, &hi), &lo) in batch {
                let key = (u64::from(bits) << 32) | index;
                let slot = &mut keys_hi[hi as usize];
                *slot = (*slot).min(key);
                let slot = &mut keys_lo[lo as usize];
                *slot = (*slot).min(key);
                binned += usize::from(bits != SKIPPED_BITS);
                index += 1;
            }
        }
        binned
    }
}

/// Pixels whose points are gathered together, so that many loads of scattered points are
/// in flight at once, before they are transformed with vector instructions.
const GATHER: usize = 72;

/// How many pixels ahead of the gather the points are prefetched.
const PREFETCH_AHEAD: usize = 2 * GATHER;

/// Asks for the cache line of `point`, without waiting for it.
#[inline(always)]
fn prefetch(point: &[f32; 3]) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch changes no memory and cannot fault; the address is a live
    // reference's.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(point.as_ptr().cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = point;
}

multiversion! {
    /// Sets every pixel of `pixel_points` to its nearest point in `keys` (indices into the
    /// concatenation of `halves`), moved to the body as in [`bin_points`] (so with the same
    /// bits), and writes each pixel's range (0 where empty) into `depth`. Returns the
    /// pixels filled. The equivalent of [`PixelPoints::fill_from_nearest`] and
    /// [`write_depth`](crate::write_depth).
    pub(crate) fn write_nearest_points(
        keys: &[u64],
        halves: [&[[f32; 3]]; 2],
        body_from_world: &BodyFromWorld,
        pixel_points: &mut PixelPoints,
        depth: &mut [f32],
    ) -> usize {
        let grid = pixel_points.grid();
        let all_keys = keys;
        assert_eq!(keys.len(), grid.pixel_count(), "keys buffer size");
        assert_eq!(depth.len(), grid.pixel_count(), "depth buffer size");
        let body_from_world = *body_from_world;
        // An empty pixel reads some point and drops it: the first, or a dummy.
        let dummy = [[0.0f32; 3]];
        let halves = if halves[0].is_empty() && halves[1].is_empty() {
            [&dummy[..], &[][..]]
        } else {
            halves
        };
        let split = halves[0].len();
        let any_point = 0;
        let mut gathered = [[0.0f32; 3]; GATHER];
        let mut filled = 0;
        for v in 0..grid.height {
            let [x, y, z, range] = pixel_points.row_mut(v);
            for start in (0..grid.width).step_by(GATHER) {
                let end = (start + GATHER).min(grid.width);
                let pixels = v * grid.width + start..v * grid.width + end;
                let keys = &keys[pixels.clone()];
                // The scattered loads, without a branch between the ring's halves (which
                // half a pixel's point is in is unpredictable).
                let point_of = |key: u64| {
                    let index = if range_sq_of(key).is_some() {
                        index_of(key) as usize
                    } else {
                        any_point
                    };
                    let in_newer = usize::from(index >= split);
                    &halves[in_newer][index - split * in_newer]
                };
                let ahead = &all_keys[(pixels.start + PREFETCH_AHEAD).min(all_keys.len())..];
                for (point, &key) in gathered.iter_mut().zip(keys) {
                    *point = *point_of(key);
                }
                for &key in ahead.iter().take(keys.len()) {
                    prefetch(point_of(key));
                }
                let outputs = x[start..end]
                    .iter_mut()
                    .zip(&mut y[start..end])
                    .zip(&mut z[start..end])
                    .zip(&mut range[start..end])
                    .zip(&mut depth[pixels]);
                for ((&point, &key), ((((x, y), z), range), depth)) in
                    gathered.iter().zip(keys).zip(outputs)
                {
                    let found = range_sq_of(key).is_some();
                    let [px, py, pz] = body_from_world.apply(point);
                    let [px, py, pz] = [
                        if found { px } else { 0.0 },
                        if found { py } else { 0.0 },
                        if found { pz } else { 0.0 },
                    ];
                    // The expression of `PixelPoints::fill`.
                    let r = (px * px + py * py + pz * pz).sqrt();
                    (*x, *y, *z, *range, *depth) = (px, py, pz, r, r);
                    filled += usize::from(r > 0.0);
                }
            }
            pixel_points.wrap_row(v);
        }
        filled
    }
}

/// Writes the range of each pixel's nearest point (0 where empty) into `depth`; returns
/// the pixels filled.
pub(crate) fn write_depth_from_keys(keys: &[u64], depth: &mut [f32]) -> usize {
    let mut filled = 0;
    for (d, &key) in depth.iter_mut().zip(keys) {
        let range_sq = range_sq_of(key);
        *d = range_sq.map_or(0.0, f32::sqrt);
        filled += usize::from(range_sq.is_some());
    }
    filled
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::Isa;
    use crate::{project, write_depth, Nearest, SphericalPoints};
    use glam::{DQuat, DVec3};

    /// Random world points about `centre`, with repeats (equal ranges), points inside the
    /// minimum range, at the body, and far away.
    fn awkward_points(seed: u64, count: usize, centre: [f32; 3]) -> Vec<[f32; 3]> {
        let mut state = seed;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        // About the centre: at it, within the minimum range, repeats, far and near.
        let mut offsets: Vec<[f32; 3]> = Vec::with_capacity(count);
        while offsets.len() < count {
            let kind = next();
            let offset = if kind < 0.02 {
                [0.0; 3]
            } else if kind < 0.05 {
                [0.05 * next(), 0.0, -0.05 * next()]
            } else if kind < 0.1 && !offsets.is_empty() {
                offsets[(next() * offsets.len() as f32) as usize % offsets.len()]
            } else {
                let scale = if kind < 0.15 { 1e4 } else { 20.0 };
                [next(), next(), next()].map(|c| (2.0 * c - 1.0) * scale)
            };
            offsets.push(offset);
        }
        offsets
            .iter()
            .map(|o| std::array::from_fn(|i| centre[i] + o[i]))
            .collect()
    }

    /// The fused pass on each instruction set equals `SphericalPoints` + `project` +
    /// `write_depth`, bit for bit, including which point of equal range each pixel keeps.
    #[test]
    fn fused_pass_equals_spherical_points_and_project_on_every_isa() {
        let position = DVec3::new(3.0, -1.0, 0.5);
        let orientation = DQuat::from_rotation_z(0.4) * DQuat::from_rotation_y(-0.3);
        let body_from_world = BodyFromWorld::inverse_of(position, orientation);
        let points = awkward_points(7, 40_000, position.as_vec3().to_array());
        let (older, newer) = points.split_at(25_123);
        let min_range_m = 0.1f32;

        let mut spherical = SphericalPoints::with_capacity(points.len());
        spherical.extend_from_world(older, &body_from_world, min_range_m);
        spherical.extend_from_world(newer, &body_from_world, min_range_m);
        let [x, y, z] = spherical.points_in_body();
        for grid in [Grid::HI, Grid::LO] {
            let mut nearest = vec![Nearest::EMPTY; grid.pixel_count()];
            let expected_binned = project(&spherical, grid, &mut nearest).expect("sized");
            let mut expected_depth = vec![0.0; grid.pixel_count()];
            let expected_filled = write_depth(grid, &nearest, &mut expected_depth).expect("sized");
            assert!(expected_filled > 0);
            // The index of each pixel's first point of shortest range.
            let mut first_nearest = vec![None; grid.pixel_count()];
            let mut shortest = vec![f32::INFINITY; grid.pixel_count()];
            for (i, &range_sq) in spherical.range_sq().iter().enumerate() {
                let pixel = grid.pixel_of(spherical.azimuth()[i], spherical.polar()[i]) as usize;
                if range_sq < shortest[pixel] {
                    (shortest[pixel], first_nearest[pixel]) = (range_sq, Some(i));
                }
            }
            let duplicates = (1..points.len()).filter(|&i| points[..i].contains(&points[i]));
            assert!(
                duplicates.take(10).count() == 10,
                "the test needs equal ranges"
            );
            for isa in Isa::all_available() {
                let mut keys_hi = vec![EMPTY_KEY; Grid::HI.pixel_count()];
                let mut keys_lo = vec![EMPTY_KEY; Grid::LO.pixel_count()];
                let min_range_sq = min_range_m * min_range_m;
                let mut binned = 0;
                for (part, first) in [(older, 0), (newer, older.len() as u32)] {
                    binned += bin_points(
                        isa,
                        part,
                        first,
                        &body_from_world,
                        min_range_sq,
                        &mut keys_hi,
                        &mut keys_lo,
                    );
                }
                assert_eq!(binned, expected_binned, "{isa:?}");
                assert!(binned < points.len(), "some points should be skipped");
                let keys = if grid == Grid::HI { &keys_hi } else { &keys_lo };
                let mut depth = vec![1.0; grid.pixel_count()];
                assert_eq!(write_depth_from_keys(keys, &mut depth), expected_filled);
                assert_eq!(depth, expected_depth, "{isa:?} {grid:?}");
                for (pixel, (&key, n)) in keys.iter().zip(&nearest).enumerate() {
                    let Some(_) = range_sq_of(key) else {
                        assert!(n.is_empty(), "{isa:?} {grid:?} pixel {pixel}");
                        continue;
                    };
                    let i = index_of(key) as usize;
                    assert_eq!(n.point(), Some([x[i], y[i], z[i]]), "{isa:?} {grid:?}");
                    assert_eq!(Some(i), first_nearest[pixel], "{isa:?} {grid:?} {pixel}");
                }
            }
        }
    }
}
