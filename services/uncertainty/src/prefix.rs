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
use crate::information::{
    add_outer_product, add_translation_information, point_to_plane_jacobian, CHANNELS,
};
use crate::mask::ColumnRun;
use crate::pixel::{classify_pixel, PixelCounts, PixelSample};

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

/// The prefix sum of one row.
#[derive(Debug, Clone)]
pub struct RowPrefixSum {
    sums: Box<[[f64; CHANNELS]; WIDTH + 1]>,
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

    /// [`fill`](Self::fill) in AVX2's 4 lanes of `f64` instead of SSE2's 2: the same IEEE
    /// products and sums (never fused), so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fill_avx2(&mut self, row: RowInputs<'_>, counts: &mut PixelCounts) {
        self.fill_row(row, counts);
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
