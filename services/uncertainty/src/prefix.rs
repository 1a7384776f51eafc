//! The cyclic prefix sum of the packed information along one panorama row.
//!
//! Entry `u` holds the sum over the row's columns `0..u`, so the information of any cyclic
//! run of columns is one or two differences, whatever the rotor angle. The sampler fills
//! one row and reads it for every sample angle before moving on, so the 63 KB row stays in
//! cache (a whole-panorama table would be 7.5 MB, read back from memory).

use aeos_isa::{Isa, Level};
use aeos_types::Panorama;

use crate::coverage::{is_stale, Unexplored};
use crate::fov::SensorFov;
use crate::grid::{PixelDirections, WIDTH};
#[cfg(target_arch = "x86_64")]
use glam::DVec3;

use crate::information::{
    add_outer_product, add_translation_information, point_to_plane_jacobian, CHANNELS,
};
use crate::mask::ColumnRun;
use crate::pixel::{check_pixel, classify_pixel, PixelCheck, PixelCounts, PixelSample};

/// What the prefix sum of row `v` is made from.
#[derive(Debug, Clone, Copy)]
pub struct RowInputs<'a> {
    pub panorama: &'a Panorama,
    pub v: usize,
    /// Row `v`'s normals, averaged or not.
    pub normals: &'a [[f32; 3]],
    pub directions: &'a PixelDirections,
    pub fov: &'a SensorFov,
    /// Row `v`'s view times: its empty pixels not looked at lately get the information of
    /// a surface facing the sensor.
    pub unexplored: Option<Unexplored<'a>>,
}

/// What a pixel adds to the row's sum.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PixelKind {
    Nothing,
    Constraint,
    Unexplored,
}

/// One row's pixels, classified: the first pass of the AVX2 fill.
#[derive(Debug, Clone)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
struct RowWork {
    kind: [PixelKind; WIDTH],
    /// Points and normals (as stored, not unit) of the constraints, in lanes `[x y z 0]`.
    points: [[f64; 4]; WIDTH],
    normals: [[f64; 4]; WIDTH],
    /// The normals' squared lengths (1 where no constraint) and inverse lengths.
    length_squared: [f64; WIDTH],
    inverse_length: [f64; WIDTH],
}

/// The prefix sum of one row.
#[derive(Debug, Clone)]
pub struct RowPrefixSum {
    sums: Box<[[f64; CHANNELS]; WIDTH + 1]>,
    /// The AVX2 fill's first pass.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    work: Box<RowWork>,
    /// The instruction set the sums are made with.
    isa: Isa,
}

impl RowPrefixSum {
    /// Sums made with the best instruction set of this CPU.
    pub fn new() -> Self {
        Self::with_isa(Isa::detect())
    }

    /// Sums made with `isa`; every instruction set gives the same bits.
    pub fn with_isa(isa: Isa) -> Self {
        Self {
            sums: Box::new([[0.0; CHANNELS]; WIDTH + 1]),
            work: Box::new(RowWork {
                kind: [PixelKind::Nothing; WIDTH],
                points: [[0.0; 4]; WIDTH],
                normals: [[0.0; 4]; WIDTH],
                length_squared: [1.0; WIDTH],
                inverse_length: [1.0; WIDTH],
            }),
            isa,
        }
    }

    /// Fills the sum from `row` and counts its pixels into `counts`.
    pub fn fill(&mut self, row: RowInputs<'_>, counts: &mut PixelCounts) {
        match self.isa.level() {
            Level::Baseline => self.fill_row(row, counts),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: an `Isa` of level `Avx2Fma` or above exists only where run-time
            // detection found AVX2 (and FMA) on this CPU.
            Level::Avx2Fma | Level::Avx512 | Level::Avx512Vnni => unsafe {
                self.fill_avx2(row, counts)
            },
        }
    }

    /// [`fill`](Self::fill) with each constraint's products and sums in AVX2's 4 lanes of
    /// `f64`, the running sum held in registers: the same IEEE products and sums (never
    /// fused), so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fill_avx2(&mut self, row: RowInputs<'_>, counts: &mut PixelCounts) {
        use std::arch::x86_64::*;
        let RowInputs {
            panorama,
            v,
            normals,
            directions,
            fov,
            unexplored,
        } = row;
        // Three passes, so that no pixel's square root and division (the long chain) waits
        // on the previous pixel's: every pixel's class, point and normal as stored; the
        // normals' inverse lengths four at a time; the sums.
        let work = &mut self.work;
        #[allow(
            clippy::needless_range_loop,
            reason = "u indexes several rows and the directions"
        )]
        for u in 0..WIDTH {
            let pixel = v * WIDTH + u;
            let check = check_pixel(
                panorama.depth_hi[pixel],
                normals[u],
                fov.min_range,
                fov.max_range,
            );
            work.kind[u] = match check {
                PixelCheck::Usable {
                    range,
                    normal,
                    length_squared,
                } => {
                    counts.constraints += 1;
                    let p = directions.direction_in_body(u, v) * range;
                    work.points[u] = [p.x, p.y, p.z, 0.0];
                    work.normals[u] = [normal.x, normal.y, normal.z, 0.0];
                    work.length_squared[u] = length_squared;
                    PixelKind::Constraint
                }
                PixelCheck::Skipped(sample) => {
                    counts.count(&sample);
                    // Keeps the inverse lengths' pass free of NaN and division by zero.
                    work.length_squared[u] = 1.0;
                    match (sample, &unexplored) {
                        (PixelSample::Empty, Some(unexplored))
                            if is_stale(
                                unexplored.last_viewed_ns[u],
                                unexplored.stale_before_ns,
                            ) =>
                        {
                            counts.unexplored += 1;
                            PixelKind::Unexplored
                        }
                        _ => PixelKind::Nothing,
                    }
                }
            };
        }
        const _: () = assert!(WIDTH.is_multiple_of(4));
        for (inverse, length_squared) in work
            .inverse_length
            .chunks_exact_mut(4)
            .zip(work.length_squared.chunks_exact(4))
        {
            // SAFETY: both chunks are four f64.
            unsafe {
                let length = _mm256_sqrt_pd(_mm256_loadu_pd(length_squared.as_ptr()));
                _mm256_storeu_pd(
                    inverse.as_mut_ptr(),
                    _mm256_div_pd(_mm256_set1_pd(1.0), length),
                );
            }
        }
        let mut running = Running::zero();
        running.store(&mut self.sums[0]);
        for u in 0..WIDTH {
            match work.kind[u] {
                PixelKind::Constraint => {
                    // SAFETY: each is a whole `[f64; 4]` of the work arrays.
                    let (p, n) = unsafe {
                        (
                            _mm256_loadu_pd(work.points[u].as_ptr()),
                            _mm256_loadu_pd(work.normals[u].as_ptr()),
                        )
                    };
                    // `normal * length_squared.sqrt().recip()`, lane by lane.
                    let n = _mm256_mul_pd(n, _mm256_set1_pd(work.inverse_length[u]));
                    running.add_constraint(p, n);
                }
                PixelKind::Unexplored => {
                    if let Some(unexplored) = &unexplored {
                        running.add_translation_information(
                            directions.direction_in_body(u, v),
                            unexplored.weight,
                        );
                    }
                }
                PixelKind::Nothing => {}
            }
            running.store(&mut self.sums[u + 1]);
        }
    }

    #[inline(always)]
    fn fill_row(&mut self, row: RowInputs<'_>, counts: &mut PixelCounts) {
        let RowInputs {
            panorama,
            v,
            normals,
            directions,
            fov,
            unexplored,
        } = row;
        let mut running = [0.0; CHANNELS];
        copy_channels(&running, &mut self.sums[0]);
        #[allow(
            clippy::needless_range_loop,
            reason = "u indexes several rows and the directions"
        )]
        for u in 0..WIDTH {
            let pixel = v * WIDTH + u;
            let direction = directions.direction_in_body(u, v);
            let sample = classify_pixel(
                panorama.depth_hi[pixel],
                normals[u],
                direction,
                fov.min_range,
                fov.max_range,
            );
            counts.count(&sample);
            match sample {
                PixelSample::Constraint {
                    point_in_body,
                    normal_in_body,
                } => {
                    let jacobian = point_to_plane_jacobian(point_in_body, normal_in_body);
                    add_outer_product(&jacobian, &mut running);
                }
                PixelSample::Empty => {
                    if let Some(unexplored) = &unexplored {
                        if is_stale(unexplored.last_viewed_ns[u], unexplored.stale_before_ns) {
                            add_translation_information(direction, unexplored.weight, &mut running);
                            counts.unexplored += 1;
                        }
                    }
                }
                _ => {}
            }
            copy_channels(&running, &mut self.sums[u + 1]);
        }
    }

    /// Adds the information of `run` shifted by `shift` columns (`< WIDTH`).
    #[inline]
    pub fn add_run(&self, run: ColumnRun, shift: usize, sum: &mut [f64; CHANNELS]) {
        let low = (run.start + shift) % WIDTH;
        let high = low + run.len;
        if high <= WIDTH {
            let (end, begin) = (&self.sums[high], &self.sums[low]);
            for k in 0..CHANNELS {
                sum[k] += end[k] - begin[k];
            }
        } else {
            let (total, begin, wrapped) =
                (&self.sums[WIDTH], &self.sums[low], &self.sums[high - WIDTH]);
            for k in 0..CHANNELS {
                sum[k] += total[k] - begin[k] + wrapped[k];
            }
        }
    }
}

/// The running sum of a row in registers, in the lanes of [`CHANNELS`]' order: channels
/// `4i..4i + 4` in `lanes[i]`, the last two in `tail`.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Running {
    lanes: [std::arch::x86_64::__m256d; 5],
    tail: std::arch::x86_64::__m128d,
}

#[cfg(target_arch = "x86_64")]
const _: () = assert!(CHANNELS == 5 * 4 + 2);

#[cfg(target_arch = "x86_64")]
impl Running {
    #[inline]
    #[target_feature(enable = "avx2")]
    fn zero() -> Self {
        use std::arch::x86_64::*;
        Self {
            lanes: [_mm256_setzero_pd(); 5],
            tail: _mm_setzero_pd(),
        }
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn store(&self, to: &mut [f64; CHANNELS]) {
        use std::arch::x86_64::*;
        // SAFETY: the five 4-lane stores and the 2-lane one write channels 0..22 of `to`.
        unsafe {
            for (i, lanes) in self.lanes.iter().enumerate() {
                _mm256_storeu_pd(to.as_mut_ptr().add(4 * i), *lanes);
            }
            _mm_storeu_pd(to.as_mut_ptr().add(20), self.tail);
        }
    }

    /// Adds `J J^T` for `J = [p x n; n]` and one to the count: `p` and `n` in lanes
    /// `[x y z 0]`. The products are [`add_outer_product`]'s, operand for operand, and
    /// glam's cross product's.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn add_constraint(&mut self, p: std::arch::x86_64::__m256d, n: std::arch::x86_64::__m256d) {
        use std::arch::x86_64::*;
        // [y z x w] and [z x y w] of a vector.
        const YZXW: i32 = 0b11_00_10_01;
        const ZXYW: i32 = 0b11_01_00_10;
        let m = _mm256_sub_pd(
            _mm256_mul_pd(
                _mm256_permute4x64_pd::<YZXW>(p),
                _mm256_permute4x64_pd::<ZXYW>(n),
            ),
            _mm256_mul_pd(
                _mm256_permute4x64_pd::<YZXW>(n),
                _mm256_permute4x64_pd::<ZXYW>(p),
            ),
        );
        let mx = _mm256_permute4x64_pd::<0b00_00_00_00>(m);
        let my = _mm256_permute4x64_pd::<0b01_01_01_01>(m);
        let mz = _mm256_permute4x64_pd::<0b10_10_10_10>(m);
        let nx = _mm256_permute4x64_pd::<0b00_00_00_00>(n);
        // [n_x n_y n_z m_x]
        let n_mx = _mm256_blend_pd::<0b1000>(n, mx);
        let count = _mm256_blend_pd::<0b1000>(_mm256_mul_pd(nx, n), _mm256_set1_pd(1.0));
        // [n_y n_y n_z m_y] and [n_y n_z n_z m_y]
        let left = _mm256_blend_pd::<0b1000>(_mm256_permute4x64_pd::<0b00_10_01_01>(n), my);
        let right = _mm256_blend_pd::<0b1000>(_mm256_permute4x64_pd::<0b00_10_10_01>(n), my);
        let products = [
            _mm256_mul_pd(mx, n_mx),
            _mm256_mul_pd(my, n_mx),
            _mm256_mul_pd(mz, n_mx),
            count,
            _mm256_mul_pd(left, right),
        ];
        for (lanes, product) in self.lanes.iter_mut().zip(products) {
            *lanes = _mm256_add_pd(*lanes, product);
        }
        // [m_y m_z] [m_z m_z]
        let tail = _mm_mul_pd(
            _mm256_castpd256_pd128(_mm256_permute4x64_pd::<0b00_00_10_01>(m)),
            _mm256_castpd256_pd128(mz),
        );
        self.tail = _mm_add_pd(self.tail, tail);
    }

    /// [`add_translation_information`] on the registers: the lanes it does not touch get
    /// `+0.0`, which changes no sum (a running sum from `+0.0` is never `-0.0`).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn add_translation_information(&mut self, d: DVec3, weight: f64) {
        use std::arch::x86_64::*;
        let w = d * weight;
        // Channels 12-14: w_x [d_x d_y d_z], the count untouched.
        let first = _mm256_mul_pd(_mm256_set1_pd(w.x), _mm256_set_pd(0.0, d.z, d.y, d.x));
        // Channels 16-18: [w_y w_y w_z] [d_y d_z d_z], channel 19 untouched.
        let second = _mm256_mul_pd(
            _mm256_set_pd(0.0, w.z, w.y, w.y),
            _mm256_set_pd(0.0, d.z, d.z, d.y),
        );
        self.lanes[3] = _mm256_add_pd(self.lanes[3], first);
        self.lanes[4] = _mm256_add_pd(self.lanes[4], second);
    }
}

impl Default for RowPrefixSum {
    fn default() -> Self {
        Self::new()
    }
}

/// Element by element: a plain array assignment of this size becomes a `memcpy` call,
/// which cost a quarter of the fill.
#[allow(clippy::manual_memcpy)]
#[inline(always)]
fn copy_channels(from: &[f64; CHANNELS], to: &mut [f64; CHANNELS]) {
    for k in 0..CHANNELS {
        to[k] = from[k];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::HEIGHT;

    /// The fill on every instruction set of this CPU gives the baseline's bits, on pixels
    /// of every class and with the unexplored information.
    #[test]
    fn every_lane_width_gives_the_same_bits() {
        let mut panorama: Box<Panorama> = bytemuck::zeroed_box();
        for (pixel, (range, normal)) in panorama
            .depth_hi
            .iter_mut()
            .zip(panorama.normal_hi.iter_mut())
            .enumerate()
        {
            let h = (pixel as u32).wrapping_mul(2_654_435_761) >> 8;
            *range = match h % 11 {
                0 => 0.0,
                1 => f32::NAN,
                2 => 0.05,
                _ => 0.5 + (h % 1000) as f32 * 0.02,
            };
            let c = |salt: u32| ((h ^ salt).wrapping_mul(40_503) % 2001) as f32 / 1000.0 - 1.0;
            *normal = if h.is_multiple_of(13) {
                [0.0; 3]
            } else {
                [c(1), c(2), c(3)]
            };
        }
        let directions = PixelDirections::new();
        let fov = SensorFov::mid360_tilted();
        let last_viewed_ns: Vec<u64> = (0..WIDTH as u64).map(|u| u * 1_000_000).collect();
        let bits = |sum: &RowPrefixSum| {
            sum.sums
                .iter()
                .flat_map(|c| c.map(f64::to_bits))
                .collect::<Vec<_>>()
        };
        let mut baseline = RowPrefixSum::with_isa(Isa::baseline());
        for v in [0, 1, HEIGHT / 2, HEIGHT - 1] {
            let normals = &panorama.normal_hi[v * WIDTH..(v + 1) * WIDTH];
            let row = RowInputs {
                panorama: &panorama,
                v,
                normals,
                directions: &directions,
                fov: &fov,
                unexplored: Some(Unexplored {
                    last_viewed_ns: &last_viewed_ns,
                    stale_before_ns: 200_000_000,
                    weight: 0.7,
                }),
            };
            let mut baseline_counts = PixelCounts::default();
            baseline.fill(row, &mut baseline_counts);
            assert!(
                baseline_counts.constraints > 0 && baseline_counts.unexplored > 0,
                "{baseline_counts:?}"
            );
            for isa in Isa::all_available() {
                let mut on_isa = RowPrefixSum::with_isa(isa);
                let mut counts = PixelCounts::default();
                on_isa.fill(row, &mut counts);
                assert_eq!(counts, baseline_counts, "{isa:?} row {v}");
                assert_eq!(bits(&on_isa), bits(&baseline), "{isa:?} row {v}");
            }
        }
    }
}
