//! Spherical projection: body-frame points -> shortest-range point per azimuth-elevation
//! bin, for any grid size.

use aeos_types::{PANORAMA_HI_HEIGHT, PANORAMA_HI_WIDTH, PANORAMA_LO_HEIGHT, PANORAMA_LO_WIDTH};

use crate::simd::{multiversion, Isa};
use crate::{PanoramaError, SphericalPoints};

/// Points processed per batch: pixels are computed for a batch in a loop without branches
/// (it vectorises), then the points are scattered.
const BATCH: usize = 256;

/// The size of a panorama. Column u covers azimuth `[u, u + 1) * 2 pi / width - pi`, row v
/// covers elevation `pi/2 - [v, v + 1) * pi / height`; pixels are row-major.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Grid {
    pub width: usize,
    pub height: usize,
}

impl Grid {
    /// The high-resolution panorama (1-degree bins).
    pub const HI: Grid = Grid {
        width: PANORAMA_HI_WIDTH,
        height: PANORAMA_HI_HEIGHT,
    };
    /// The network's panorama.
    pub const LO: Grid = Grid {
        width: PANORAMA_LO_WIDTH,
        height: PANORAMA_LO_HEIGHT,
    };

    pub fn pixel_count(&self) -> usize {
        self.width * self.height
    }

    /// Azimuth (rad) at fractional column `u`; `u + 0.5` is the pixel centre.
    pub fn azimuth_at(&self, u: f64) -> f64 {
        u / self.width as f64 * std::f64::consts::TAU - std::f64::consts::PI
    }

    /// Elevation (rad) at fractional row `v`; `v + 0.5` is the pixel centre.
    pub fn elevation_at(&self, v: f64) -> f64 {
        std::f64::consts::FRAC_PI_2 - v / self.height as f64 * std::f64::consts::PI
    }

    /// Unit direction in the body frame through the centre of pixel (u, v).
    pub fn pixel_centre_direction(&self, u: usize, v: usize) -> [f64; 3] {
        let azimuth = self.azimuth_at(u as f64 + 0.5);
        let elevation = self.elevation_at(v as f64 + 0.5);
        [
            elevation.cos() * azimuth.cos(),
            elevation.cos() * azimuth.sin(),
            elevation.sin(),
        ]
    }

    /// The row-major pixel of azimuth and polar-angle fractions in [0, 1] (see
    /// [`project`]); branch-free.
    #[inline(always)]
    pub(crate) fn pixel_of(&self, azimuth: f32, polar: f32) -> u32 {
        let (width, last_row) = (self.width as i32, self.height as i32 - 1);
        let (width_f, height_f) = (self.width as f32, self.height as f32);
        let column = truncate(azimuth * width_f);
        let column = if column >= width {
            column - width
        } else {
            column
        };
        let row = truncate(polar * height_f);
        let row = if row > last_row { last_row } else { row };
        (row * width + column) as u32
    }

    fn check(&self, buffer: &'static str, len: usize) -> Result<(), PanoramaError> {
        if len == self.pixel_count() {
            return Ok(());
        }
        Err(PanoramaError::BufferSize {
            buffer,
            width: self.width,
            height: self.height,
            expected: self.pixel_count(),
            actual: len,
        })
    }
}

/// The shortest-range point of a bin: its squared range (infinite for an empty bin) and the
/// point itself, in the body frame, so that the normals need no lookup.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(16))]
pub struct Nearest {
    pub range_sq: f32,
    pub point_in_body: [f32; 3],
}

impl Nearest {
    pub const EMPTY: Nearest = Nearest {
        range_sq: f32::INFINITY,
        point_in_body: [0.0; 3],
    };

    pub fn is_empty(&self) -> bool {
        self.range_sq == f32::INFINITY
    }

    /// The range in metres, 0 for an empty bin.
    pub fn range(&self) -> f32 {
        if self.is_empty() {
            0.0
        } else {
            self.range_sq.sqrt()
        }
    }

    /// This or the candidate, whichever is nearer (this on a tie).
    #[inline(always)]
    fn nearer(self, range_sq: f32, point_in_body: [f32; 3]) -> Nearest {
        // Bit masks rather than a branch (which the compiler would emit for a select):
        // whether a point is nearer is unpredictable.
        let nearer = range_sq < self.range_sq;
        let keep = 0u32.wrapping_sub(u32::from(!nearer));
        let pick =
            |new: f32, old: f32| f32::from_bits((new.to_bits() & !keep) | (old.to_bits() & keep));
        let [x, y, z] = self.point_in_body;
        Nearest {
            range_sq: pick(range_sq, self.range_sq),
            point_in_body: [
                pick(point_in_body[0], x),
                pick(point_in_body[1], y),
                pick(point_in_body[2], z),
            ],
        }
    }

    /// The point, if the bin has one.
    pub fn point(&self) -> Option<[f32; 3]> {
        (!self.is_empty()).then_some(self.point_in_body)
    }
}

/// `value as i32` for `value` in `[0, 2e9]` (NaN and values below 0 give 0, larger values
/// 2e9). Unlike a plain `as i32`, which saturates at the limits of `i32` and which LLVM
/// compiles lane by lane, this converts a whole vector with one instruction.
#[inline(always)]
fn truncate(value: f32) -> i32 {
    // Not `clamp`, which keeps NaN: `f32::max` returns the other operand for NaN.
    #[allow(clippy::manual_clamp)]
    let clamped = value.max(0.0).min(2.0e9);
    // SAFETY: `clamped` is finite and in [0, 2e9], below `i32::MAX`, so its truncation is
    // representable.
    unsafe { clamped.to_int_unchecked::<i32>() }
}

/// Projects `points` onto `grid`, overwriting `nearest` with the shortest-range point of
/// each bin ([`Nearest::EMPTY`] where none falls; of equal ranges the first). Skipped
/// points (infinite range) are left out. Returns the number of points binned.
///
/// The bins are `u = floor(azimuth * W)` (azimuth 1, i.e. +pi, wraps to column 0) and
/// `v = min(floor(polar * H), H - 1)`.
pub fn project(
    points: &SphericalPoints,
    grid: Grid,
    nearest: &mut [Nearest],
) -> Result<usize, PanoramaError> {
    grid.check("nearest", nearest.len())?;
    let isa = Isa::detect();
    nearest.fill(Nearest::EMPTY);
    let [azimuth, polar, range_sq] = [points.azimuth(), points.polar(), points.range_sq()];
    let [x, y, z] = points.points_in_body();
    let count = points.len();
    let mut pixels = [0u32; BATCH];
    let mut binned = 0;
    let mut start = 0;
    while start < count {
        let end = (start + BATCH).min(count);
        let pixels = &mut pixels[..end - start];
        bin_batch_for(isa, grid, &azimuth[start..end], &polar[start..end], pixels);
        let candidates = range_sq[start..end]
            .iter()
            .zip(&x[start..end])
            .zip(&y[start..end])
            .zip(&z[start..end]);
        for (&pixel, (((&range_sq, &x), &y), &z)) in pixels.iter().zip(candidates) {
            let slot = &mut nearest[pixel as usize];
            *slot = slot.nearer(range_sq, [x, y, z]);
            binned += usize::from(range_sq != f32::INFINITY);
        }
        start = end;
    }
    Ok(binned)
}

/// The pixel of each point of a batch; branch-free, so that it vectorises.
#[inline(always)]
fn bin_batch(grid: Grid, azimuth: &[f32], polar: &[f32], pixels: &mut [u32]) {
    for ((&azimuth, &polar), pixel) in azimuth.iter().zip(polar).zip(pixels.iter_mut()) {
        *pixel = grid.pixel_of(azimuth, polar);
    }
}

multiversion! {
    fn bin_batch_for(grid: Grid, azimuth: &[f32], polar: &[f32], pixels: &mut [u32]) {
        bin_batch(grid, azimuth, polar, pixels);
    }
}

/// Writes the range of each bin (0 where empty) into `depth`; returns the pixels filled.
pub fn write_depth(
    grid: Grid,
    nearest: &[Nearest],
    depth: &mut [f32],
) -> Result<usize, PanoramaError> {
    grid.check("nearest", nearest.len())?;
    grid.check("depth", depth.len())?;
    let mut filled = 0;
    for (d, n) in depth.iter_mut().zip(nearest) {
        *d = n.range();
        filled += usize::from(!n.is_empty());
    }
    Ok(filled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The pixel of one point.
    fn pixel_of(grid: Grid, point: [f32; 3]) -> Option<(usize, usize)> {
        let mut points = SphericalPoints::with_capacity(1);
        points.extend_from_body(&[point], 0.0);
        let mut nearest = vec![Nearest::EMPTY; grid.pixel_count()];
        project(&points, grid, &mut nearest).expect("grid-sized buffer");
        let pixel = nearest.iter().position(|n| !n.is_empty())?;
        Some((pixel % grid.width, pixel / grid.width))
    }

    /// Exact (f64, libm) bin of a direction, and its distance in radians to the nearest bin
    /// edge in azimuth and in elevation.
    fn exact_bin(grid: Grid, p: [f64; 3]) -> ((usize, usize), f64) {
        let range = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let u =
            (std::f64::consts::PI + p[1].atan2(p[0])) / std::f64::consts::TAU * grid.width as f64;
        let v = (std::f64::consts::FRAC_PI_2 - (p[2] / range).asin()) / std::f64::consts::PI
            * grid.height as f64;
        let edge_u = (u - u.round()).abs() * std::f64::consts::TAU / grid.width as f64;
        let edge_v = (v - v.round()).abs() * std::f64::consts::PI / grid.height as f64;
        let u = (u as usize) % grid.width;
        let v = (v as usize).min(grid.height - 1);
        ((u, v), edge_u.min(edge_v))
    }

    #[test]
    fn pixel_convention_matches_the_documented_formula() {
        let grid = Grid::HI;
        assert_eq!(pixel_of(grid, [1.0, 0.0, 0.0]), Some((180, 90)));
        assert_eq!(pixel_of(grid, [0.0, 1.0, 0.0]), Some((270, 90)));
        assert_eq!(pixel_of(grid, [0.0, -1.0, 0.0]), Some((90, 90)));
        assert_eq!(pixel_of(grid, [-1.0, 0.0, 0.0]), Some((0, 90)));
        assert_eq!(pixel_of(grid, [-1.0, -1e-3, 0.0]), Some((0, 90)));
        assert_eq!(pixel_of(grid, [-1.0, 1e-3, 0.0]), Some((359, 90)));
        assert_eq!(pixel_of(grid, [1.0, 0.0, 0.5]).map(|p| p.1), Some(63)); // 26.6 deg up
        assert_eq!(pixel_of(grid, [0.0, 0.0, 2.0]), Some((180, 0)));
        assert_eq!(pixel_of(grid, [0.0, 0.0, -2.0]), Some((180, 179)));
        assert_eq!(pixel_of(Grid::LO, [1.0, 0.0, 0.0]), Some((40, 20)));
    }

    #[test]
    fn shortest_range_wins_and_close_points_are_skipped() {
        let mut points = SphericalPoints::with_capacity(4);
        points.extend_from_body(
            &[
                [3.0, 0.0, 0.0],
                [2.0, 0.001, 0.0],
                [0.05, 0.0, 0.0],
                [0.0, 0.0, 0.0],
            ],
            0.1,
        );
        let grid = Grid::HI;
        let mut nearest = vec![Nearest::EMPTY; grid.pixel_count()];
        assert_eq!(project(&points, grid, &mut nearest), Ok(2));
        let bin = nearest[90 * 360 + 180];
        assert_eq!(bin.point(), Some([2.0, 0.001, 0.0]));
        assert!((bin.range() - 2.0).abs() < 1e-6);
        let mut depth = vec![0.0; grid.pixel_count()];
        assert_eq!(write_depth(grid, &nearest, &mut depth), Ok(1));
        assert_eq!(depth[90 * 360 + 180], bin.range());
    }

    #[test]
    fn wrong_buffer_size_is_an_error() {
        let points = SphericalPoints::with_capacity(0);
        let mut nearest = vec![Nearest::EMPTY; 10];
        assert!(matches!(
            project(&points, Grid::LO, &mut nearest),
            Err(PanoramaError::BufferSize {
                buffer: "nearest",
                expected: 3200,
                actual: 10,
                ..
            })
        ));
    }

    /// Both grids through the one routine equal a brute-force f64 min per bin over
    /// random points kept clear (by 1e-4 rad) of bin edges.
    #[test]
    fn hi_and_lo_match_a_brute_force_min_per_bin() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for grid in [Grid::HI, Grid::LO] {
            let mut points_in_body = Vec::with_capacity(200_000);
            let mut expected = vec![f64::INFINITY; grid.pixel_count()];
            while points_in_body.len() < 200_000 {
                let p = [next() * 2.0 - 1.0, next() * 2.0 - 1.0, next() * 2.0 - 1.0];
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let range = 0.5 + 20.0 * next();
                let p = [p[0] / r * range, p[1] / r * range, p[2] / r * range];
                let p32 = p.map(|c| c as f32);
                let ((u, v), edge) = exact_bin(grid, p32.map(f64::from));
                if !(1e-3..=1.0).contains(&r) || edge < 1e-4 {
                    continue;
                }
                let range32 = p32
                    .iter()
                    .map(|&c| f64::from(c).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let slot = &mut expected[v * grid.width + u];
                *slot = slot.min(range32);
                points_in_body.push(p32);
            }
            let mut points = SphericalPoints::with_capacity(points_in_body.len());
            points.extend_from_body(&points_in_body, 0.0);
            let mut nearest = vec![Nearest::EMPTY; grid.pixel_count()];
            let binned = project(&points, grid, &mut nearest).expect("grid-sized buffer");
            assert_eq!(binned, points.len());
            for (pixel, (n, e)) in nearest.iter().zip(&expected).enumerate() {
                if e.is_infinite() {
                    assert!(n.is_empty(), "{grid:?} pixel {pixel} should be empty");
                } else {
                    let got = f64::from(n.range());
                    assert!(
                        (got - e).abs() <= 1e-6 * e,
                        "{grid:?} pixel {pixel}: {got} vs {e}"
                    );
                }
            }
        }
    }

    proptest! {
        /// Projecting a point and taking its pixel's centre gives a direction within half a
        /// pixel in azimuth and in elevation (plus the arctangent's error).
        #[test]
        fn pixel_centre_is_within_half_a_pixel_of_the_point(
            azimuth in -std::f64::consts::PI..std::f64::consts::PI,
            elevation in -std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2,
            range in 0.2f64..200.0,
            lo in any::<bool>(),
        ) {
            let grid = if lo { Grid::LO } else { Grid::HI };
            let p = [
                range * elevation.cos() * azimuth.cos(),
                range * elevation.cos() * azimuth.sin(),
                range * elevation.sin(),
            ];
            let p32 = p.map(|c| c as f32);
            let (u, v) = pixel_of(grid, p32).expect("one point, one pixel");
            let p = p32.map(f64::from);
            let azimuth = p[1].atan2(p[0]);
            let elevation = (p[2] / (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()).asin();
            let centre = grid.pixel_centre_direction(u, v);
            let centre_azimuth = centre[1].atan2(centre[0]);
            let centre_elevation = centre[2].asin();
            let tolerance = f64::from(crate::FAST_ATAN2_MAX_ERROR) + 1e-6;
            let mut azimuth_error = (azimuth - centre_azimuth).abs();
            azimuth_error = azimuth_error.min(std::f64::consts::TAU - azimuth_error);
            let half_column = std::f64::consts::PI / grid.width as f64;
            let half_row = std::f64::consts::FRAC_PI_2 / grid.height as f64;
            // Within f32 rounding of the pole the azimuth is undefined.
            if elevation.abs() < std::f64::consts::FRAC_PI_2 - 1e-3 {
                prop_assert!(azimuth_error <= half_column + tolerance, "azimuth off by {azimuth_error}");
            }
            prop_assert!((elevation - centre_elevation).abs() <= half_row + tolerance);
        }
    }
}
