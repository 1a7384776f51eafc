//! Surface normals from neighbouring pixels of a panorama.

use crate::pixel_points::PixelRow;
use crate::{PanoramaError, PixelPoints};

/// Normals are left unknown when the two tangents are closer to parallel than this
/// (sine squared of the angle between them: about 0.6 degrees).
const MIN_TANGENT_SIN_SQ: f32 = 1e-4;

/// Writes, per pixel, the unit normal of the surface through the pixel's point and its
/// neighbours' points, oriented towards the sensor (`n . p < 0`), or 0 where unknown.
///
/// The tangents are the differences between the right and left neighbours (azimuth, with
/// wrap) and between the upper and lower ones (elevation); where one neighbour is empty or
/// across a depth discontinuity (its range differs from the centre's by more than
/// `max_relative_jump` of it) the centre takes its place; where both are, the normal is
/// unknown. Returns the normals filled.
pub fn estimate_normals(
    pixel_points: &PixelPoints,
    max_relative_jump: f32,
    normals: &mut [[f32; 3]],
) -> Result<usize, PanoramaError> {
    let grid = pixel_points.grid();
    if normals.len() != grid.pixel_count() {
        return Err(PanoramaError::BufferSize {
            buffer: "normals",
            width: grid.width,
            height: grid.height,
            expected: grid.pixel_count(),
            actual: normals.len(),
        });
    }
    let mut filled = 0;
    for (v, out) in normals.chunks_exact_mut(grid.width).enumerate() {
        let v = v as isize;
        filled += normals_of_row(
            [
                pixel_points.row(v, 0),
                pixel_points.row(v, -1),
                pixel_points.row(v, 1),
                pixel_points.row(v - 1, 0),
                pixel_points.row(v + 1, 0),
            ],
            max_relative_jump,
            out,
        );
    }
    Ok(filled)
}

/// Pixels handled together: a fixed-size group of identical straight-line computations
/// that the compiler turns into vector instructions.
const LANES: usize = 8;

/// One row: `rows` are the centre, left, right, upper and lower neighbours of each pixel.
fn normals_of_row(rows: [PixelRow; 5], max_relative_jump: f32, out: &mut [[f32; 3]]) -> usize {
    let mut lanes = out.chunks_exact_mut(LANES);
    let mut first = 0;
    for out in &mut lanes {
        let group = rows.map(|row| Group::<LANES>::of(row, first));
        let out: &mut [[f32; 3]; LANES] = out.try_into().expect("chunks_exact gives LANES");
        for (lane, normal) in out.iter_mut().enumerate() {
            *normal = normal_at(&group, lane, max_relative_jump);
        }
        first += LANES;
    }
    for (lane, normal) in lanes.into_remainder().iter_mut().enumerate() {
        let single = rows.map(|row| Group::<1>::of(row, first + lane));
        *normal = normal_at(&single, 0, max_relative_jump);
    }
    out.iter().filter(|n| **n != [0.0; 3]).count()
}

/// `N` consecutive pixels of a row, as fixed-size arrays (no bounds checks in the lanes).
struct Group<'a, const N: usize>([&'a [f32; N]; 4]);

impl<'a, const N: usize> Group<'a, N> {
    fn of(row: PixelRow<'a>, first: usize) -> Self {
        let cut = |values: &'a [f32]| -> &'a [f32; N] {
            values[first..first + N]
                .try_into()
                .expect("a slice of N values")
        };
        Group([cut(row.x), cut(row.y), cut(row.z), cut(row.range)])
    }

    #[inline(always)]
    fn point(&self, lane: usize) -> ([f32; 3], f32) {
        let [x, y, z, range] = &self.0;
        ([x[lane], y[lane], z[lane]], range[lane])
    }
}

/// The normal at `lane` of the centre group; branch-free.
#[inline(always)]
fn normal_at<const N: usize>(
    rows: &[Group<N>; 5],
    lane: usize,
    max_relative_jump: f32,
) -> [f32; 3] {
    let [centre, left, right, up, down] = rows;
    let (c, range) = centre.point(lane);
    let max_jump = max_relative_jump * range;
    let usable = |group: &Group<N>| -> [f32; 3] {
        let ([x, y, z], r) = group.point(lane);
        let usable = (r > 0.0) & ((r - range).abs() <= max_jump);
        [
            if usable { x } else { c[0] },
            if usable { y } else { c[1] },
            if usable { z } else { c[2] },
        ]
    };
    let along_azimuth = sub(usable(right), usable(left));
    let along_elevation = sub(usable(up), usable(down));
    let normal = cross(along_azimuth, along_elevation);
    let normal_sq = dot(normal, normal);
    let tangents_sq = dot(along_azimuth, along_azimuth) * dot(along_elevation, along_elevation);
    let known = (range > 0.0) & (normal_sq > MIN_TANGENT_SIN_SQ * tangents_sq);
    let towards_sensor = if dot(normal, c) > 0.0 { -1.0 } else { 1.0 };
    let scale = if known {
        towards_sensor / normal_sq.sqrt()
    } else {
        0.0
    };
    [normal[0] * scale, normal[1] * scale, normal[2] * scale]
}

#[inline(always)]
fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Grid;

    #[test]
    fn floor_normal_points_up_towards_the_sensor_and_empty_pixels_have_none() {
        // The plane z = -2 (a floor) seen from the origin, over the lower rows.
        let grid = Grid::HI;
        let mut pixels = PixelPoints::new(grid);
        pixels.fill(|i| {
            let (u, v) = (i % grid.width, i / grid.width);
            let d = grid.pixel_centre_direction(u, v);
            (v >= grid.height / 2 + 5).then(|| d.map(|c| (c * -2.0 / d[2]) as f32))
        });
        let mut normals = vec![[9.0; 3]; grid.pixel_count()];
        let filled = estimate_normals(&pixels, 0.1, &mut normals).expect("grid-sized buffer");
        assert!(filled > 0);
        for (i, normal) in normals.iter().enumerate() {
            if pixels.get(i % grid.width, i / grid.width).is_none() {
                assert_eq!(*normal, [0.0; 3]);
            } else if *normal != [0.0; 3] {
                assert!(normal[2] > 0.9999, "{normal:?}");
            }
        }
        // The nadir row has a normal everywhere, including across the azimuth wrap.
        let last = grid.height - 1;
        assert!(normals[last * grid.width..].iter().all(|n| n[2] > 0.9999));
    }

    #[test]
    fn depth_discontinuity_is_not_bridged() {
        // One near pixel among far ones: no usable neighbour, no normal.
        let grid = Grid {
            width: 8,
            height: 4,
        };
        let mut pixels = PixelPoints::new(grid);
        pixels.fill(|i| {
            let range = if i == 10 { 1.0 } else { 5.0 };
            let d = grid.pixel_centre_direction(i % grid.width, i / grid.width);
            Some(d.map(|c| (c * range) as f32))
        });
        let mut normals = vec![[0.0; 3]; grid.pixel_count()];
        estimate_normals(&pixels, 0.1, &mut normals).expect("grid-sized buffer");
        assert_eq!(normals[10], [0.0; 3]);
        assert_ne!(normals[12], [0.0; 3]);
    }

    #[test]
    fn wrong_buffer_size_is_an_error() {
        let pixels = PixelPoints::new(Grid::LO);
        let mut normals = vec![[0.0; 3]; 5];
        assert!(matches!(
            estimate_normals(&pixels, 0.1, &mut normals),
            Err(PanoramaError::BufferSize {
                buffer: "normals",
                ..
            })
        ));
    }
}
