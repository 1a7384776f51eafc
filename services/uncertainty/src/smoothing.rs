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

use aeos_types::Panorama;

use crate::grid::{HEIGHT, WIDTH};

/// A window mean of a panorama's normals, one row at a time; owns its buffers, a few
/// rows' worth, so that they stay in cache.
#[derive(Debug, Clone)]
pub struct SmoothedNormals {
    half_width: usize,
    /// The sums along rows (cyclic in azimuth) of the last `2k + 1` rows, row `w` in slot
    /// `w % (2k + 1)`.
    along_rows: Vec<[f32; 3]>,
    /// Which row each slot holds.
    slot_rows: Vec<Option<usize>>,
    /// One row's normals that count ([`usable_normal`]).
    usable: Vec<[f32; 3]>,
    /// One row's window sums.
    column_sums: Vec<[f32; 3]>,
    /// The last row made.
    normals: Vec<[f32; 3]>,
}

impl SmoothedNormals {
    /// `half_width` k: the window is `(2k + 1) x (2k + 1)` pixels (0: the normals as they
    /// are).
    pub fn new(half_width: usize) -> Self {
        let slots = 2 * half_width + 1;
        Self {
            half_width,
            along_rows: vec![[0.0; 3]; slots * WIDTH],
            slot_rows: vec![None; slots],
            usable: vec![[0.0; 3]; WIDTH],
            column_sums: vec![[0.0; 3]; WIDTH],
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
        let k = self.half_width;
        let source = &panorama.normal_hi[v * WIDTH..(v + 1) * WIDTH];
        if k == 0 {
            return source;
        }
        let (top, bottom) = (v.saturating_sub(k), (v + k + 1).min(HEIGHT));
        for w in top..bottom {
            self.fill_along_row(panorama, w);
        }
        // Each pixel's sum of its column's row sums, top to bottom, a whole row at once.
        let slots = 2 * k + 1;
        let sums = &mut self.column_sums[..];
        sums.fill([0.0; 3]);
        for w in top..bottom {
            let slot = w % slots;
            for (sum, n) in sums
                .iter_mut()
                .zip(&self.along_rows[slot * WIDTH..(slot + 1) * WIDTH])
            {
                add(sum, n);
            }
        }
        let ranges = &panorama.depth_hi[v * WIDTH..(v + 1) * WIDTH];
        for (((out, own), &range), sum) in self
            .normals
            .iter_mut()
            .zip(source)
            .zip(ranges)
            .zip(sums.iter())
        {
            if usable_normal(range, own) == [0.0; 3] {
                // Unknown, bad or without a range: left for the sampler to classify.
                *out = *own;
                continue;
            }
            let length = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
            // Opposed normals (a thin sheet seen from both sides) can cancel out.
            *out = if length > 1e-3 {
                [sum[0] / length, sum[1] / length, sum[2] / length]
            } else {
                *own
            };
        }
        &self.normals
    }

    /// Makes row `w`'s sums along azimuth unless its slot holds them already.
    fn fill_along_row(&mut self, panorama: &Panorama, w: usize) {
        let k = self.half_width;
        let slot = w % (2 * k + 1);
        if self.slot_rows[slot] == Some(w) {
            return;
        }
        let span = w * WIDTH..(w + 1) * WIDTH;
        for ((out, n), &range) in self
            .usable
            .iter_mut()
            .zip(&panorama.normal_hi[span.clone()])
            .zip(&panorama.depth_hi[span])
        {
            *out = usable_normal(range, n);
        }
        let usable = &self.usable;
        let out = &mut self.along_rows[slot * WIDTH..(slot + 1) * WIDTH];
        let window = (2 * k + 1).min(WIDTH);
        let mut sum = [0.0f32; 3];
        for offset in 0..window {
            add(&mut sum, &usable[(offset + WIDTH - k) % WIDTH]);
        }
        for u in 0..WIDTH {
            out[u] = sum;
            // The columns u - k and u + k + 1, wrapped without a division.
            let leaving = if u >= k { u - k } else { u + WIDTH - k };
            let entering = if u + k + 1 < WIDTH {
                u + k + 1
            } else {
                u + k + 1 - WIDTH
            };
            sub(&mut sum, &usable[leaving]);
            add(&mut sum, &usable[entering]);
        }
        self.slot_rows[slot] = Some(w);
    }
}

/// The normal of a pixel with a finite positive range and a finite normal; zero (counts
/// for nothing) otherwise, so that NaN never spreads to the neighbours.
#[inline(always)]
fn usable_normal(range: f32, normal: &[f32; 3]) -> [f32; 3] {
    if range.is_finite() && range > 0.0 && normal.iter().all(|c| c.is_finite()) {
        *normal
    } else {
        [0.0; 3]
    }
}

#[inline(always)]
fn add(sum: &mut [f32; 3], n: &[f32; 3]) {
    sum[0] += n[0];
    sum[1] += n[1];
    sum[2] += n[2];
}

#[inline(always)]
fn sub(sum: &mut [f32; 3], n: &[f32; 3]) {
    sum[0] -= n[0];
    sum[1] -= n[1];
    sum[2] -= n[2];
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
