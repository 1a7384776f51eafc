//! The panorama's normals averaged over a small window of pixels before they become
//! constraints.
//!
//! The panorama's normals come from each pixel's nearest neighbours (1 deg apart), so a
//! few centimetres of range noise tilt them by about 0.15 rad. Over the thousands of wall
//! pixels of a tunnel those random tilts add up to information along the tunnel's axis
//! that no surface gives: measured in a simulated road tunnel, U rated the axis known to
//! a few millimetres, and the rotor was steered by that noise. The mean of the known
//! normals in a `(2k + 1)^2` window (then made unit again) shrinks the noise by about
//! `2k + 1` when the noise is independent (about `k` measured in the tunnel), the invented
//! information by its square; edges blur by `k` pixels. Unknown normals, NaN and pixels
//! without a range stay as they are and count for nothing in their neighbours' means.

use aeos_isa::{Isa, Level};
use aeos_types::Panorama;

use crate::grid::{HEIGHT, WIDTH};

/// Rows whose sums along azimuth are made in one pass: their running sums are
/// independent chains, so the processor overlaps them instead of waiting on one.
const ROWS_PER_PASS: usize = 4;
const _: () = assert!(ROWS_PER_PASS <= HEIGHT);

/// A window mean of a panorama's normals, one row at a time; owns its buffers, a few
/// rows' worth, so that they stay in cache. Components are kept apart (x, y, z) so that
/// whole rows are added and normalised in SIMD lanes.
///
/// The arithmetic is fixed, pixel by pixel: along a row a running sum (start with the
/// `2k + 1` columns from `u - k`, then per column subtract `u - k` and add `u + k + 1`,
/// wrapped), down the window from 0 adding the rows top to bottom, then three divisions
/// by the length. Any faster version must keep it, so that flights stay bit for bit the
/// same.
#[derive(Debug, Clone)]
pub struct SmoothedNormals {
    half_width: usize,
    /// The instruction set the rows are made with.
    isa: Isa,
    /// The sums along rows (cyclic in azimuth) of the last rows made, per component,
    /// row `w` in slot `w % slots`.
    along_rows: [Vec<f32>; 3],
    /// Which row each slot holds.
    slot_rows: Vec<Option<usize>>,
    /// A pass's rows of normals that count ([`usable_normal`]), per component.
    usable: [Vec<f32>; 3],
    /// A pass's rows of sums along azimuth, per component.
    pass_sums: [Vec<f32>; 3],
    /// One row's window sums, per component.
    column_sums: [Vec<f32>; 3],
    /// The last row made.
    normals: Vec<[f32; 3]>,
}

impl SmoothedNormals {
    /// `half_width` k: the window is `(2k + 1) x (2k + 1)` pixels (0: the normals as they
    /// are). Rows are made with the best instruction set of this CPU.
    pub fn new(half_width: usize) -> Self {
        Self::with_isa(half_width, Isa::detect())
    }

    /// [`new`](Self::new), making rows with `isa`; every instruction set gives the same
    /// bits.
    pub fn with_isa(half_width: usize, isa: Isa) -> Self {
        // A pass starting at row w keeps rows down to w - 2k: those of the window in use.
        let slots = 2 * half_width + ROWS_PER_PASS;
        let rows = |n: usize| std::array::from_fn(|_| vec![0.0; n * WIDTH]);
        Self {
            half_width,
            isa,
            along_rows: rows(slots),
            slot_rows: vec![None; slots],
            usable: rows(ROWS_PER_PASS),
            pass_sums: rows(ROWS_PER_PASS),
            column_sums: rows(1),
            normals: vec![[0.0; 3]; WIDTH],
        }
    }

    /// Forgets the last panorama's rows: call before the first [`row`](Self::row) of a
    /// new one.
    pub fn start(&mut self) {
        self.slot_rows.fill(None);
    }

    /// Row `v` of `panorama`'s normals averaged over the window. Cheapest for rows taken
    /// top to bottom: each row's sums along azimuth are made once.
    pub fn row<'a>(&'a mut self, panorama: &'a Panorama, v: usize) -> &'a [[f32; 3]] {
        if self.half_width == 0 {
            return &panorama.normal_hi[v * WIDTH..(v + 1) * WIDTH];
        }
        match self.isa.level() {
            Level::Baseline => self.make_row(panorama, v),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: an `Isa` of level `Avx2Fma` or above exists only where run-time
            // detection found AVX2 (and FMA) on this CPU.
            Level::Avx2Fma | Level::Avx512 | Level::Avx512Vnni => unsafe {
                self.make_row_avx2(panorama, v)
            },
        }
        &self.normals
    }

    /// [`make_row`](Self::make_row) in 8 lanes instead of SSE2's 4: the same IEEE
    /// additions, square roots and divisions, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn make_row_avx2(&mut self, panorama: &Panorama, v: usize) {
        self.make_row(panorama, v);
    }

    #[inline(always)]
    fn make_row(&mut self, panorama: &Panorama, v: usize) {
        let k = self.half_width;
        let (top, bottom) = (v.saturating_sub(k), (v + k + 1).min(HEIGHT));
        for w in top..bottom {
            if self.slot_rows[w % self.slot_rows.len()] != Some(w) {
                self.fill_along_rows(panorama, w);
            }
        }
        let slots = self.slot_rows.len();
        for (sums, along) in self.column_sums.iter_mut().zip(&self.along_rows) {
            sums.fill(0.0);
            for w in top..bottom {
                let slot = w % slots;
                for (sum, &n) in sums
                    .iter_mut()
                    .zip(&along[slot * WIDTH..(slot + 1) * WIDTH])
                {
                    *sum += n;
                }
            }
        }
        normalise_row(
            &panorama.normal_hi[v * WIDTH..(v + 1) * WIDTH],
            &panorama.depth_hi[v * WIDTH..(v + 1) * WIDTH],
            &self.column_sums,
            &mut self.normals,
        );
    }

    /// Makes the sums along azimuth of [`ROWS_PER_PASS`] rows from `w` (or the last
    /// ones of the panorama), in one pass.
    #[inline(always)]
    fn fill_along_rows(&mut self, panorama: &Panorama, w: usize) {
        let k = self.half_width;
        let first = w.min(HEIGHT - ROWS_PER_PASS);
        for lane in 0..ROWS_PER_PASS {
            let span = (first + lane) * WIDTH..(first + lane + 1) * WIDTH;
            let lane_span = lane * WIDTH..(lane + 1) * WIDTH;
            let [x, y, z] = &mut self.usable;
            for ((((x, y), z), n), &range) in x[lane_span.clone()]
                .iter_mut()
                .zip(&mut y[lane_span.clone()])
                .zip(&mut z[lane_span])
                .zip(&panorama.normal_hi[span.clone()])
                .zip(&panorama.depth_hi[span])
            {
                [*x, *y, *z] = usable_normal(range, n);
            }
        }
        for (usable, out) in self.usable.iter().zip(&mut self.pass_sums) {
            running_sums_along_rows(usable, k, out);
        }
        let slots = self.slot_rows.len();
        for lane in 0..ROWS_PER_PASS {
            let row = first + lane;
            let slot = row % slots;
            for (along, sums) in self.along_rows.iter_mut().zip(&self.pass_sums) {
                along[slot * WIDTH..(slot + 1) * WIDTH]
                    .copy_from_slice(&sums[lane * WIDTH..(lane + 1) * WIDTH]);
            }
            self.slot_rows[slot] = Some(row);
        }
    }
}

/// One component's cyclic window sums along [`ROWS_PER_PASS`] rows of `usable` (row after
/// row) into `out`.
#[inline(always)]
fn running_sums_along_rows(usable: &[f32], k: usize, out: &mut [f32]) {
    let window = (2 * k + 1).min(WIDTH);
    let row = |lane: usize| &usable[lane * WIDTH..(lane + 1) * WIDTH];
    let rows: [&[f32]; ROWS_PER_PASS] = std::array::from_fn(row);
    let mut sums = [0.0f32; ROWS_PER_PASS];
    for offset in 0..window {
        let column = (offset + WIDTH - k) % WIDTH;
        for (sum, row) in sums.iter_mut().zip(&rows) {
            *sum += row[column];
        }
    }
    for u in 0..WIDTH {
        // The columns u - k and u + k + 1, wrapped without a division.
        let leaving = if u >= k { u - k } else { u + WIDTH - k };
        let entering = if u + k + 1 < WIDTH {
            u + k + 1
        } else {
            u + k + 1 - WIDTH
        };
        for (lane, (sum, row)) in sums.iter_mut().zip(&rows).enumerate() {
            out[lane * WIDTH + u] = *sum;
            *sum -= row[leaving];
            *sum += row[entering];
        }
    }
}

/// Each pixel's window sum made unit, or its own normal where it does not count (unknown,
/// bad or without a range: left for the sampler to classify) or where the sum cancels out
/// (opposed normals, a thin sheet seen from both sides). Branch-free, so it runs in SIMD
/// lanes; the square root and divisions are IEEE's, the same in every lane width.
#[inline(always)]
fn normalise_row(
    source: &[[f32; 3]],
    ranges: &[f32],
    [sum_x, sum_y, sum_z]: &[Vec<f32>; 3],
    out: &mut [[f32; 3]],
) {
    for (((((out, own), &range), &x), &y), &z) in out
        .iter_mut()
        .zip(source)
        .zip(ranges)
        .zip(sum_x)
        .zip(sum_y)
        .zip(sum_z)
    {
        let counts = usable_normal(range, own) != [0.0; 3];
        let length = (x * x + y * y + z * z).sqrt();
        let smoothed = [x / length, y / length, z / length];
        *out = if counts & (length > 1e-3) {
            smoothed
        } else {
            *own
        };
    }
}

/// The normal of a pixel with a finite positive range and a finite normal; zero (counts
/// for nothing) otherwise, so that NaN never spreads to the neighbours.
#[inline(always)]
fn usable_normal(range: f32, normal: &[f32; 3]) -> [f32; 3] {
    let finite = range.is_finite()
        & (range > 0.0)
        & normal[0].is_finite()
        & normal[1].is_finite()
        & normal[2].is_finite();
    if finite {
        *normal
    } else {
        [0.0; 3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panorama_with(normal: impl Fn(usize, usize) -> [f32; 3]) -> Box<Panorama> {
        let mut panorama: Box<Panorama> = bytemuck::zeroed_box();
        for v in 0..HEIGHT {
            for u in 0..WIDTH {
                panorama.normal_hi[v * WIDTH + u] = normal(u, v);
                panorama.depth_hi[v * WIDTH + u] = 5.0;
            }
        }
        panorama
    }

    #[test]
    fn the_window_mean_of_noisy_normals_is_closer_to_the_surface() {
        // A floor's normal +z tilted by a pseudo-random +-0.15 in x per pixel.
        let tilt = |u: usize, v: usize| {
            let h = (u as u32).wrapping_mul(2_654_435_761) ^ (v as u32).wrapping_mul(40_503);
            (h % 1000) as f32 / 1000.0 * 0.3 - 0.15
        };
        let panorama = panorama_with(|u, v| {
            let n = [tilt(u, v), 0.0, 1.0];
            let l = (n[0] * n[0] + 1.0).sqrt();
            [n[0] / l, 0.0, 1.0 / l]
        });
        let mut smoothed = SmoothedNormals::new(2);
        smoothed.start();
        let rows: Vec<Vec<[f32; 3]>> = (0..HEIGHT)
            .map(|v| smoothed.row(&panorama, v).to_vec())
            .collect();
        let spread = |normals: &dyn Fn(usize, usize) -> [f32; 3]| {
            let mut sum = 0.0;
            for v in 60..120 {
                for u in 0..WIDTH {
                    sum += normals(u, v)[0].powi(2);
                }
            }
            (sum / (60 * WIDTH) as f32).sqrt()
        };
        let before = spread(&|u, v| panorama.normal_hi[v * WIDTH + u]);
        let after = spread(&|u, v| rows[v][u]);
        assert!(after < before / 3.0, "{after} against {before}");
        for row in &rows {
            for n in row {
                let length = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                assert!((length - 1.0).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn unknown_normals_stay_unknown_and_do_not_pull_their_neighbours() {
        let panorama = panorama_with(|u, _| {
            if u % 2 == 0 {
                [0.0; 3]
            } else {
                [0.0, 1.0, 0.0]
            }
        });
        let mut smoothed = SmoothedNormals::new(3);
        smoothed.start();
        for v in [0, 1, HEIGHT / 2, HEIGHT - 1] {
            for (u, n) in smoothed.row(&panorama, v).iter().enumerate() {
                let expected = if u % 2 == 0 {
                    [0.0; 3]
                } else {
                    [0.0, 1.0, 0.0]
                };
                assert_eq!(*n, expected, "({u}, {v})");
            }
        }
    }

    /// The averaging as first written, pixel by pixel: the arithmetic the fast version
    /// must keep bit for bit.
    fn reference_row(panorama: &Panorama, k: usize, v: usize) -> Vec<[f32; 3]> {
        let usable_at = |w: usize, u: usize| {
            let n = panorama.normal_hi[w * WIDTH + u];
            let range = panorama.depth_hi[w * WIDTH + u];
            if range.is_finite() && range > 0.0 && n.iter().all(|c| c.is_finite()) {
                n
            } else {
                [0.0; 3]
            }
        };
        let along_row = |w: usize| {
            let mut sum = [0.0f32; 3];
            for offset in 0..(2 * k + 1).min(WIDTH) {
                let n = usable_at(w, (offset + WIDTH - k) % WIDTH);
                (0..3).for_each(|c| sum[c] += n[c]);
            }
            let mut out = vec![[0.0f32; 3]; WIDTH];
            for (u, out) in out.iter_mut().enumerate() {
                *out = sum;
                let leaving = usable_at(w, (u + WIDTH - k) % WIDTH);
                let entering = usable_at(w, (u + k + 1) % WIDTH);
                (0..3).for_each(|c| sum[c] -= leaving[c]);
                (0..3).for_each(|c| sum[c] += entering[c]);
            }
            out
        };
        let rows: Vec<Vec<[f32; 3]>> = (v.saturating_sub(k)..(v + k + 1).min(HEIGHT))
            .map(along_row)
            .collect();
        (0..WIDTH)
            .map(|u| {
                let own = panorama.normal_hi[v * WIDTH + u];
                if usable_at(v, u) == [0.0; 3] {
                    return own;
                }
                let mut sum = [0.0f32; 3];
                for row in &rows {
                    (0..3).for_each(|c| sum[c] += row[u][c]);
                }
                let length = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
                if length > 1e-3 {
                    [sum[0] / length, sum[1] / length, sum[2] / length]
                } else {
                    own
                }
            })
            .collect()
    }

    /// Noisy normals with holes of every kind: NaN, infinite, zero normals, zero, negative
    /// and NaN ranges, and opposed neighbours that cancel out.
    fn awkward_panorama() -> Box<Panorama> {
        let hash = |u: usize, v: usize, salt: u32| {
            let h = (u as u32).wrapping_mul(2_654_435_761)
                ^ (v as u32).wrapping_mul(40_503)
                ^ salt.wrapping_mul(97_531);
            h.wrapping_mul(2_246_822_519) >> 8
        };
        let mut panorama = panorama_with(|u, v| {
            let c = |salt| (hash(u, v, salt) % 2001) as f32 / 1000.0 - 1.0;
            let sign = if (u / 7 + v / 5) % 2 == 0 { 1.0 } else { -1.0 };
            [c(1) * 0.3, c(2) * 0.3, sign]
        });
        for v in 0..HEIGHT {
            for u in 0..WIDTH {
                let pixel = v * WIDTH + u;
                match hash(u, v, 9) % 23 {
                    0 => panorama.normal_hi[pixel] = [f32::NAN, 0.0, 1.0],
                    1 => panorama.normal_hi[pixel] = [0.0, f32::INFINITY, 1.0],
                    2 => panorama.normal_hi[pixel] = [0.0; 3],
                    3 => panorama.depth_hi[pixel] = 0.0,
                    4 => panorama.depth_hi[pixel] = -2.0,
                    5 => panorama.depth_hi[pixel] = f32::NAN,
                    6 => panorama.normal_hi[pixel] = [-0.0, -0.0, -0.0],
                    _ => {}
                }
            }
        }
        panorama
    }

    fn bits(row: &[[f32; 3]]) -> Vec<[u32; 3]> {
        row.iter().map(|n| n.map(f32::to_bits)).collect()
    }

    #[test]
    fn rows_are_bit_for_bit_the_reference_in_any_order_and_lane_width() {
        let panorama = awkward_panorama();
        for k in [1, 2, 3, 16] {
            let expected: Vec<_> = (0..HEIGHT)
                .map(|v| bits(&reference_row(&panorama, k, v)))
                .collect();
            // Top to bottom from the first row, from a middle row (a field of view's
            // first seen row), and in a scattered order.
            let scattered: Vec<usize> = (0..HEIGHT).map(|i| (i * 67 + 11) % HEIGHT).collect();
            let orders = [
                (0..HEIGHT).collect::<Vec<_>>(),
                (HEIGHT / 3..HEIGHT).collect(),
                scattered,
            ];
            for isa in Isa::all_available() {
                let mut smoothed = SmoothedNormals::with_isa(k, isa);
                for order in &orders {
                    smoothed.start();
                    for &v in order {
                        assert_eq!(
                            bits(smoothed.row(&panorama, v)),
                            expected[v],
                            "k {k}, {isa:?}, row {v}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_zero_half_width_copies_the_normals() {
        let panorama = panorama_with(|u, v| [u as f32, v as f32, 1.0]);
        let mut copied = SmoothedNormals::new(0);
        copied.start();
        assert_eq!(
            copied.row(&panorama, 15),
            &panorama.normal_hi[15 * WIDTH..16 * WIDTH]
        );
    }
}
