//! Which panorama pixels the sensor has looked at lately, so that an empty pixel can be
//! told apart: looked at and nothing came back (sky, beyond reach), or not looked at.
//!
//! The panorama is built from the local map of recent scans, so a direction the rotor has
//! not pointed the sensor at for a while holds no points, and an angle that would look
//! there gets no constraints: U rates it as useless although the geometry is only unknown.
//! Held at its best angle, the rotor then never learns what the others would see. The
//! sampler gives an empty pixel not looked at within `unexplored_after_s`
//! [`UncertaintyConfig::unexplored_weight`] times the information of a surface facing the
//! sensor along the pixel's direction (translation only: for `n = -d`, `p x n = 0`).
//!
//! A pixel counts as looked at when it lay in the field of view at some rotor angle
//! between the previous sample and this one (the sweep of one frame, the shorter way
//! round). Pixels are in the body frame, as the panorama is; a body that yaws shifts what
//! was looked at by its yaw, which this ignores.
//!
//! [`UncertaintyConfig::unexplored_weight`]: crate::UncertaintyConfig::unexplored_weight

use crate::grid::{shift_in_columns, HEIGHT, WIDTH};
use crate::mask::SeenMask;

/// The time each pixel was last inside the field of view (0: never).
#[derive(Debug, Clone)]
pub struct ViewCoverage {
    last_viewed_ns: Vec<u64>,
    previous: Option<(u64, usize)>,
}

impl ViewCoverage {
    pub fn new() -> Self {
        Self {
            last_viewed_ns: vec![0; WIDTH * HEIGHT],
            previous: None,
        }
    }

    /// Marks every pixel seen at some rotor angle between the previous call's and
    /// `rotor_angle` as looked at `time_ns`. Time going backwards (a replay restarted)
    /// forgets everything first.
    pub fn mark(&mut self, mask: &SeenMask, rotor_angle: f64, time_ns: u64) {
        let shift = shift_in_columns(rotor_angle);
        let (from, sweep) = match self.previous {
            Some((last_ns, last_shift)) if time_ns >= last_ns => {
                let ahead = (shift + WIDTH - last_shift) % WIDTH;
                if ahead <= WIDTH / 2 {
                    (last_shift, ahead)
                } else {
                    (shift, WIDTH - ahead)
                }
            }
            Some(_) => {
                self.last_viewed_ns.fill(0);
                (shift, 0)
            }
            None => (shift, 0),
        };
        let stamp = time_ns.max(1);
        for (v, runs) in mask.rows() {
            let row = &mut self.last_viewed_ns[v * WIDTH..(v + 1) * WIDTH];
            for run in runs {
                let columns = (run.len + sweep).min(WIDTH);
                let first = (run.start + from) % WIDTH;
                for k in 0..columns {
                    row[(first + k) % WIDTH] = stamp;
                }
            }
        }
        self.previous = Some((time_ns, shift));
    }

    /// Row `v`'s times, column 0 first.
    pub fn row(&self, v: usize) -> &[u64] {
        &self.last_viewed_ns[v * WIDTH..(v + 1) * WIDTH]
    }
}

impl Default for ViewCoverage {
    fn default() -> Self {
        Self::new()
    }
}

/// A time from [`ViewCoverage::row`] that counts as not looked at.
#[inline]
pub fn is_stale(last_viewed_ns: u64, stale_before_ns: u64) -> bool {
    last_viewed_ns == 0 || last_viewed_ns < stale_before_ns
}

/// What [`crate::prefix::RowPrefixSum::fill`] needs to give unexplored pixels their
/// information.
#[derive(Debug, Clone, Copy)]
pub struct Unexplored<'a> {
    pub last_viewed_ns: &'a [u64],
    pub stale_before_ns: u64,
    /// Information of one unexplored pixel along its direction (before `1 / sigma^2`).
    pub weight: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fov::SensorFov;
    use crate::grid::{PixelDirections, COLUMN_WIDTH};

    fn is_unexplored(coverage: &ViewCoverage, u: usize, v: usize, stale_before_ns: u64) -> bool {
        is_stale(coverage.row(v)[u], stale_before_ns)
    }

    fn mask() -> SeenMask {
        SeenMask::at_zero(&SensorFov::narrow70(), &PixelDirections::new())
    }

    fn viewed_columns(coverage: &ViewCoverage, mask: &SeenMask, time_ns: u64) -> Vec<usize> {
        let (v, _) = mask.rows().next().unwrap();
        (0..WIDTH)
            .filter(|&u| coverage.row(v)[u] == time_ns)
            .collect()
    }

    #[test]
    fn a_sweep_marks_every_angle_in_between_the_short_way_round() {
        let mask = mask();
        let mut coverage = ViewCoverage::new();
        coverage.mark(&mask, 0.0, 1_000);
        let held = viewed_columns(&coverage, &mask, 1_000);
        assert!(!held.is_empty());
        // 20 columns on: the run grows by 20, from where the last view was.
        coverage.mark(&mask, 20.0 * COLUMN_WIDTH, 2_000);
        let swept = viewed_columns(&coverage, &mask, 2_000);
        assert_eq!(swept.len(), held.len() + 20);
        assert!(held.iter().all(|u| swept.contains(u)));
        // Back 30 columns (the short way, not 330 on): 30 more, on the other side.
        coverage.mark(&mask, -10.0 * COLUMN_WIDTH, 3_000);
        let back = viewed_columns(&coverage, &mask, 3_000);
        assert_eq!(back.len(), held.len() + 30);
        assert!(held.iter().all(|u| back.contains(u)));
    }

    #[test]
    fn pixels_go_stale_after_the_window_and_time_going_back_forgets() {
        let mask = mask();
        let (v, runs) = mask.rows().next().unwrap();
        let u = runs[0].start;
        let mut coverage = ViewCoverage::new();
        assert!(is_unexplored(&coverage, u, v, 0));
        coverage.mark(&mask, 0.0, 5_000);
        assert!(!is_unexplored(&coverage, u, v, 5_000));
        assert!(is_unexplored(&coverage, u, v, 5_001));
        let opposite = (u + WIDTH / 2) % WIDTH;
        assert!(is_unexplored(&coverage, opposite, v, 0));
        coverage.mark(&mask, 0.0, 4_000);
        assert_eq!(coverage.row(v)[u], 4_000);
        assert!(is_unexplored(&coverage, opposite, v, 0));
    }
}
