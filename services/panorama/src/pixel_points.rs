//! The body-frame point behind each pixel of a panorama.

use crate::{Grid, Nearest, PanoramaError};

/// One array per coordinate (and one for the range) over the pixels of a grid, with a
/// border: an always-empty row above and below (beyond the poles) and, in each row, a copy
/// of the last column before the first and of the first after the last (the azimuth
/// wraps). Every pixel's four neighbours are then at fixed offsets, so that the normal
/// loop has no special cases and vectorises. Range 0 marks an empty pixel.
#[derive(Debug, Clone)]
pub struct PixelPoints {
    grid: Grid,
    stride: usize,
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    range: Vec<f32>,
}

/// One row of [`PixelPoints`], shifted by a neighbour's offset.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PixelRow<'a> {
    pub x: &'a [f32],
    pub y: &'a [f32],
    pub z: &'a [f32],
    pub range: &'a [f32],
}

impl PixelPoints {
    pub fn new(grid: Grid) -> Self {
        let stride = grid.width + 2;
        let len = stride * (grid.height + 2);
        Self {
            grid,
            stride,
            x: vec![0.0; len],
            y: vec![0.0; len],
            z: vec![0.0; len],
            range: vec![0.0; len],
        }
    }

    pub fn grid(&self) -> Grid {
        self.grid
    }

    #[inline(always)]
    fn offset(&self, u: usize, v: usize) -> usize {
        (v + 1) * self.stride + u + 1
    }

    /// The point of pixel (u, v), if it has one.
    pub fn get(&self, u: usize, v: usize) -> Option<[f32; 3]> {
        if u >= self.grid.width || v >= self.grid.height {
            return None;
        }
        let i = self.offset(u, v);
        (self.range[i] > 0.0).then(|| [self.x[i], self.y[i], self.z[i]])
    }

    /// Sets every pixel from `point_of_pixel` (row-major pixel index -> body-frame point, or
    /// None for an empty pixel). Returns the pixels filled.
    pub fn fill(&mut self, mut point_of_pixel: impl FnMut(usize) -> Option<[f32; 3]>) -> usize {
        let width = self.grid.width;
        let mut filled = 0;
        for v in 0..self.grid.height {
            let row = self.offset(0, v);
            for u in 0..width {
                let [x, y, z] = point_of_pixel(v * width + u).unwrap_or([0.0; 3]);
                // Same expression as the projection's, so that the range equals the depth.
                let range = (x * x + y * y + z * z).sqrt();
                filled += usize::from(range > 0.0);
                let i = row + u;
                (self.x[i], self.y[i], self.z[i], self.range[i]) = (x, y, z, range);
            }
            self.wrap_row(v);
        }
        filled
    }

    /// Sets every pixel to the point of its bin in `nearest`. Returns the pixels filled.
    pub fn fill_from_nearest(&mut self, nearest: &[Nearest]) -> Result<usize, PanoramaError> {
        if nearest.len() != self.grid.pixel_count() {
            return Err(PanoramaError::BufferSize {
                buffer: "nearest",
                width: self.grid.width,
                height: self.grid.height,
                expected: self.grid.pixel_count(),
                actual: nearest.len(),
            });
        }
        Ok(self.fill(|pixel| nearest[pixel].point()))
    }

    /// Row v's (in `0..height`) x, y, z and range, `width` values each, to be written;
    /// then [`wrap_row`](Self::wrap_row) sets its border.
    #[inline(always)]
    pub(crate) fn row_mut(&mut self, v: usize) -> [&mut [f32]; 4] {
        let start = self.offset(0, v);
        let end = start + self.grid.width;
        [
            &mut self.x[start..end],
            &mut self.y[start..end],
            &mut self.z[start..end],
            &mut self.range[start..end],
        ]
    }

    /// Copies row v's last column before its first and its first after its last.
    #[inline(always)]
    pub(crate) fn wrap_row(&mut self, v: usize) {
        let (row, width) = (self.offset(0, v), self.grid.width);
        for values in [&mut self.x, &mut self.y, &mut self.z, &mut self.range] {
            values[row - 1] = values[row + width - 1];
            values[row + width] = values[row];
        }
    }

    /// Row v (which may be -1 or `height`, the empty border rows), shifted by `du` columns
    /// (-1, 0 or 1); `width` values.
    #[inline(always)]
    pub(crate) fn row(&self, v: isize, du: isize) -> PixelRow<'_> {
        let start = ((v + 1) * self.stride as isize + 1 + du) as usize;
        let end = start + self.grid.width;
        PixelRow {
            x: &self.x[start..end],
            y: &self.y[start..end],
            z: &self.z[start..end],
            range: &self.range[start..end],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn border_wraps_in_azimuth_and_is_empty_beyond_the_poles() {
        let grid = Grid {
            width: 4,
            height: 3,
        };
        let mut pixels = PixelPoints::new(grid);
        let filled = pixels.fill(|i| (i != 5).then_some([1.0 + i as f32, 0.0, 0.0]));
        assert_eq!(filled, 11);
        assert_eq!(pixels.get(1, 1), None);
        assert_eq!(pixels.get(2, 1), Some([7.0, 0.0, 0.0]));
        let row = pixels.row(1, -1);
        assert_eq!(row.x[0], 8.0, "left of column 0 is column 3");
        let row = pixels.row(1, 1);
        assert_eq!(row.x[3], 5.0, "right of column 3 is column 0");
        assert!(pixels
            .row(-1, 0)
            .range
            .iter()
            .chain(pixels.row(3, 0).range)
            .all(|&r| r == 0.0));
    }
}
