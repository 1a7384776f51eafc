//! The pixels a sensor sees at rotor angle 0, as cyclic column runs per row.
//!
//! The rotor turns about the body z axis, which is the panorama's pole, so the mask at
//! angle theta is the mask at 0 shifted by theta in azimuth: pixel (u, v) is seen at a
//! shift of k columns iff pixel (u - k, v) is seen at 0. Rows keep their elevation.

use crate::fov::SensorFov;
use crate::grid::{PixelDirections, HEIGHT, PIXEL_MARGIN, WIDTH};

/// Columns `start, start + 1, .., start + len - 1` (mod the width) of one row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColumnRun {
    pub start: usize,
    pub len: usize,
}

/// The rows a sensor can see and, per row, the runs of columns seen at rotor angle 0.
#[derive(Debug, Clone)]
pub struct SeenMask {
    /// `(row, first run, end of runs)` for each row with at least one seen pixel.
    rows: Vec<(usize, usize, usize)>,
    runs: Vec<ColumnRun>,
}

impl SeenMask {
    /// The mask at rotor angle 0 from the per-pixel test (pixel centre in the field of view
    /// grown by [`PIXEL_MARGIN`]).
    pub fn at_zero(fov: &SensorFov, directions: &PixelDirections) -> Self {
        let mut rows = Vec::new();
        let mut runs = Vec::new();
        let mut seen = [false; WIDTH];
        for v in 0..HEIGHT {
            for (u, s) in seen.iter_mut().enumerate() {
                *s = fov.sees(directions.direction_in_body(u, v), 0.0, PIXEL_MARGIN);
            }
            let first = runs.len();
            push_cyclic_runs(&seen, &mut runs);
            if runs.len() > first {
                rows.push((v, first, runs.len()));
            }
        }
        Self { rows, runs }
    }

    /// The seen rows, each with its runs at rotor angle 0, top row first.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = (usize, &[ColumnRun])> + '_ {
        self.rows
            .iter()
            .map(|&(v, first, end)| (v, &self.runs[first..end]))
    }

    pub fn row_count(&self) -> usize {
        self.rows.len()
    }

    /// Whether pixel (u, v) is seen when the mask is shifted by `shift` columns.
    pub fn contains(&self, u: usize, v: usize, shift: usize) -> bool {
        let Some(&(_, first, end)) = self.rows.iter().find(|&&(row, _, _)| row == v) else {
            return false;
        };
        let column_at_zero = (u + WIDTH - shift % WIDTH) % WIDTH;
        self.runs[first..end]
            .iter()
            .any(|run| (column_at_zero + WIDTH - run.start) % WIDTH < run.len)
    }

    /// Pixels seen at any one angle.
    pub fn seen_pixels(&self) -> usize {
        self.runs.iter().map(|run| run.len).sum()
    }
}

/// Appends the runs of `true` in the cyclic row `seen`; a run crossing column 0 is one run.
fn push_cyclic_runs(seen: &[bool; WIDTH], runs: &mut Vec<ColumnRun>) {
    let Some(first_gap) = seen.iter().position(|&s| !s) else {
        runs.push(ColumnRun {
            start: 0,
            len: WIDTH,
        });
        return;
    };
    // Start scanning just after a gap so that no run is cut by the wrap.
    let mut run_start = None;
    for step in 1..=WIDTH {
        let u = (first_gap + step) % WIDTH;
        match (seen[u], run_start) {
            (true, None) => run_start = Some((u, step)),
            (false, Some((start, start_step))) => {
                runs.push(ColumnRun {
                    start,
                    len: step - start_step,
                });
                run_start = None;
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs_of(seen: &[bool; WIDTH]) -> Vec<ColumnRun> {
        let mut runs = Vec::new();
        push_cyclic_runs(seen, &mut runs);
        runs
    }

    #[test]
    fn runs_wrap_around_column_zero() {
        let mut seen = [false; WIDTH];
        for u in (350..WIDTH).chain(0..5).chain(100..120) {
            seen[u] = true;
        }
        assert_eq!(
            runs_of(&seen),
            vec![
                ColumnRun {
                    start: 100,
                    len: 20
                },
                ColumnRun {
                    start: 350,
                    len: 15
                },
            ]
        );
        assert_eq!(
            runs_of(&[true; WIDTH]),
            vec![ColumnRun {
                start: 0,
                len: WIDTH
            }]
        );
        assert!(runs_of(&[false; WIDTH]).is_empty());
    }

    #[test]
    fn shifted_mask_equals_the_per_pixel_test_at_whole_degrees() {
        let directions = PixelDirections::new();
        for fov in [SensorFov::mid360_tilted(), SensorFov::narrow70()] {
            let mask = SeenMask::at_zero(&fov, &directions);
            for shift in [0usize, 1, 37, 90, 181, 359] {
                let theta = shift as f64 * crate::grid::COLUMN_WIDTH;
                for v in 0..HEIGHT {
                    for u in 0..WIDTH {
                        let direct =
                            fov.sees(directions.direction_in_body(u, v), theta, PIXEL_MARGIN);
                        assert_eq!(mask.contains(u, v, shift), direct, "({u}, {v}) at {shift}");
                    }
                }
            }
        }
    }
}
