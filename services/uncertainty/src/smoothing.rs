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

/// A window mean of a panorama's normals; owns its buffers.
#[derive(Debug, Clone)]
pub struct SmoothedNormals {
    half_width: usize,
    /// The sums along rows (cyclic in azimuth).
    along_rows: Vec<[f32; 3]>,
    /// One row's normals that count ([`usable_normal`]).
    usable: Vec<[f32; 3]>,
    /// One row's window sums.
    column_sums: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
}

impl SmoothedNormals {
    /// `half_width` k: the window is `(2k + 1) x (2k + 1)` pixels (0: the normals as they
    /// are).
    pub fn new(half_width: usize) -> Self {
        Self {
            half_width,
            along_rows: vec![[0.0; 3]; WIDTH * HEIGHT],
            usable: vec![[0.0; 3]; WIDTH],
            column_sums: vec![[0.0; 3]; WIDTH],
            normals: vec![[0.0; 3]; WIDTH * HEIGHT],
        }
    }

    /// Averages `panorama`'s normals; rows outside `rows` (first, end) are not needed and
    /// left as they were.
    pub fn update(&mut self, panorama: &Panorama, rows: (usize, usize)) {
        let k = self.half_width;
        let source = &panorama.normal_hi[..];
        if k == 0 {
            let span = rows.0 * WIDTH..rows.1 * WIDTH;
            self.normals[span.clone()].copy_from_slice(&source[span]);
            return;
        }
        let first = rows.0.saturating_sub(k);
        let end = (rows.1 + k).min(HEIGHT);
        let window = (2 * k + 1).min(WIDTH);
        for v in first..end {
            let span = v * WIDTH..(v + 1) * WIDTH;
            let usable = &mut self.usable[..];
            for ((out, n), &range) in usable
                .iter_mut()
                .zip(&source[span.clone()])
                .zip(&panorama.depth_hi[span.clone()])
            {
                *out = usable_normal(range, n);
            }
            let out = &mut self.along_rows[span];
            let mut sum = [0.0f32; 3];
            for offset in 0..window {
                add(&mut sum, &usable[(offset + WIDTH - k) % WIDTH]);
            }
            for u in 0..WIDTH {
                out[u] = sum;
                sub(&mut sum, &usable[(u + WIDTH - k) % WIDTH]);
                add(&mut sum, &usable[(u + k + 1) % WIDTH]);
            }
        }
        for v in rows.0..rows.1 {
            let (top, bottom) = (v.saturating_sub(k), (v + k + 1).min(HEIGHT));
            // Each pixel's sum of its column's row sums, top to bottom, a whole row at once.
            let sums = &mut self.column_sums[..];
            sums.fill([0.0; 3]);
            for w in top..bottom {
                for (sum, n) in sums
                    .iter_mut()
                    .zip(&self.along_rows[w * WIDTH..(w + 1) * WIDTH])
                {
                    add(sum, n);
                }
            }
            let span = v * WIDTH..(v + 1) * WIDTH;
            for (((out, own), &range), sum) in self.normals[span.clone()]
                .iter_mut()
                .zip(&source[span.clone()])
                .zip(&panorama.depth_hi[span])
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
        }
    }

    /// Row `v` of the last update.
    pub fn row(&self, v: usize) -> &[[f32; 3]] {
        &self.normals[v * WIDTH..(v + 1) * WIDTH]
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
        smoothed.update(&panorama, (50, 130));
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
        let after = spread(&|u, v| smoothed.row(v)[u]);
        assert!(after < before / 3.0, "{after} against {before}");
        for v in 50..130 {
            for n in smoothed.row(v) {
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
        smoothed.update(&panorama, (0, HEIGHT));
        for v in [0, 1, HEIGHT / 2, HEIGHT - 1] {
            for (u, n) in smoothed.row(v).iter().enumerate() {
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
        copied.update(&panorama, (10, 20));
        assert_eq!(copied.row(15), &panorama.normal_hi[15 * WIDTH..16 * WIDTH]);
        assert_eq!(copied.row(9)[3], [0.0; 3]);
    }
}
