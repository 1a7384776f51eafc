//! Surface normals from neighbouring pixels of a panorama.

use crate::pixel_points::PixelRow;
use crate::simd::{multiversion, Isa};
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
    Ok(normals_of_rows(
        Isa::detect(),
        pixel_points,
        max_relative_jump,
        normals,
    ))
}

multiversion! {
    /// Every row's normals; returns the normals filled.
    fn normals_of_rows(
        pixel_points: &PixelPoints,
        max_relative_jump: f32,
        normals: &mut [[f32; 3]],
    ) -> usize {
        let width = pixel_points.grid().width;
        let mut filled = 0;
        for (v, out) in normals.chunks_exact_mut(width).enumerate() {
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
        filled
    }
}

/// Pixels handled together: each group's values are copied into fixed-size arrays, so
/// that the per-pixel computation is one loop of `LANES` identical straight-line steps,
/// which the compiler turns into vector instructions.
const LANES: usize = 8;

/// x, y, z and range of `LANES` consecutive pixels of a row (zero past its end).
type Lanes = [[f32; LANES]; 4];

/// Pixels whose normals are computed (as x, y and z arrays) before they are interleaved
/// into the output: a multiple of `LANES`.
const BLOCK: usize = 8 * LANES;

/// One row: `rows` are the centre, left, right, upper and lower neighbours of each pixel.
#[inline(always)]
fn normals_of_row(rows: [PixelRow; 5], max_relative_jump: f32, out: &mut [[f32; 3]]) -> usize {
    let [centre, left, right, up, down] = rows;
    let mut filled = 0;
    let mut block = [[0.0f32; BLOCK]; 3];
    for (index, out) in out.chunks_mut(BLOCK).enumerate() {
        let block_first = index * BLOCK;
        // Whole arrays, not copies of a variable length: the vector loads then read
        // memory rather than waiting for narrower stores to the stack. No closures or
        // `array::map` here: they may stay calls, out of the vectorised function.
        let whole_groups = out.len() / LANES;
        for group in 0..whole_groups {
            let first = block_first + group * LANES;
            let lanes = [
                whole_lanes(centre, first),
                whole_lanes(left, first),
                whole_lanes(right, first),
                whole_lanes(up, first),
                whole_lanes(down, first),
            ];
            filled += normals_of_lanes(&lanes, max_relative_jump, &mut block, group * LANES);
        }
        let rest = out.len() - whole_groups * LANES;
        if rest > 0 {
            let first = block_first + whole_groups * LANES;
            let lanes = [
                partial_lanes(centre, first, rest),
                partial_lanes(left, first, rest),
                partial_lanes(right, first, rest),
                partial_lanes(up, first, rest),
                partial_lanes(down, first, rest),
            ];
            let mut group = [[0.0f32; BLOCK]; 3];
            let known = normals_of_lanes(&lanes, max_relative_jump, &mut group, 0);
            // Lanes past the row are zeros (so unknown): they are not counted.
            filled += known;
            for (axis, values) in block.iter_mut().zip(&group) {
                let start = whole_groups * LANES;
                axis[start..start + rest].copy_from_slice(&values[..rest]);
            }
        }
        // Interleaved from whole arrays in memory, which the compiler does with shuffles.
        let [x, y, z] = &block;
        for (((normal, &x), &y), &z) in out.iter_mut().zip(x).zip(y).zip(z) {
            *normal = [x, y, z];
        }
    }
    filled
}

/// The `LANES` pixels of `row` from `first`.
#[inline(always)]
fn whole_lanes(row: PixelRow, first: usize) -> Lanes {
    [
        whole_lane(row.x, first),
        whole_lane(row.y, first),
        whole_lane(row.z, first),
        whole_lane(row.range, first),
    ]
}

#[inline(always)]
#[allow(
    clippy::expect_used,
    reason = "callers pass a first index LANES before the end"
)]
fn whole_lane(values: &[f32], first: usize) -> [f32; LANES] {
    values[first..first + LANES]
        .try_into()
        .expect("a slice of LANES values")
}

/// `count` (below `LANES`) pixels of `row` from `first`, then zeros.
#[inline(always)]
fn partial_lanes(row: PixelRow, first: usize, count: usize) -> Lanes {
    let mut lanes = [[0.0; LANES]; 4];
    for (lane, values) in lanes.iter_mut().zip([row.x, row.y, row.z, row.range]) {
        lane[..count].copy_from_slice(&values[first..first + count]);
    }
    lanes
}

/// Writes the normals of a group of pixels into `block` (x, y and z arrays) from
/// `offset`; returns how many are not 0.
#[inline(always)]
fn normals_of_lanes(
    [centre, left, right, up, down]: &[Lanes; 5],
    max_relative_jump: f32,
    block: &mut [[f32; BLOCK]; 3],
    offset: usize,
) -> usize {
    let mut normals = [[0.0; LANES]; 3];
    let mut known = [0u32; LANES];
    for lane in 0..LANES {
        let normal = normal_at(
            point_of(centre, lane),
            [
                point_of(left, lane),
                point_of(right, lane),
                point_of(up, lane),
                point_of(down, lane),
            ],
            max_relative_jump,
        );
        normals[0][lane] = normal[0];
        normals[1][lane] = normal[1];
        normals[2][lane] = normal[2];
        known[lane] = u32::from((normal[0] != 0.0) | (normal[1] != 0.0) | (normal[2] != 0.0));
    }
    for (axis, values) in block.iter_mut().zip(&normals) {
        #[allow(clippy::expect_used, reason = "a slice of exactly LANES values")]
        let out: &mut [f32; LANES] = (&mut axis[offset..offset + LANES])
            .try_into()
            .expect("a group within the block");
        *out = *values;
    }
    known.iter().sum::<u32>() as usize
}

#[inline(always)]
fn point_of(lanes: &Lanes, lane: usize) -> ([f32; 3], f32) {
    (
        [lanes[0][lane], lanes[1][lane], lanes[2][lane]],
        lanes[3][lane],
    )
}

/// The normal at a pixel from its point and range and those of its left, right, upper and
/// lower neighbours; branch-free.
#[inline(always)]
fn normal_at(
    (c, range): ([f32; 3], f32),
    [left, right, up, down]: [([f32; 3], f32); 4],
    max_relative_jump: f32,
) -> [f32; 3] {
    let max_jump = max_relative_jump * range;
    let usable = |neighbour| usable_or_centre(neighbour, (c, range), max_jump);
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

/// The neighbour's point, or the centre's where the neighbour is empty or across a depth
/// discontinuity.
#[inline(always)]
fn usable_or_centre(
    ([x, y, z], r): ([f32; 3], f32),
    (c, range): ([f32; 3], f32),
    max_jump: f32,
) -> [f32; 3] {
    let usable = (r > 0.0) & ((r - range).abs() <= max_jump);
    [
        if usable { x } else { c[0] },
        if usable { y } else { c[1] },
        if usable { z } else { c[2] },
    ]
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

    /// The documented rule pixel by pixel, without groups or vectors.
    fn reference_normals(pixels: &PixelPoints, max_relative_jump: f32) -> Vec<[f32; 3]> {
        let grid = pixels.grid();
        let at = |u: isize, v: isize| -> ([f32; 3], f32) {
            let u = u.rem_euclid(grid.width as isize) as usize;
            match usize::try_from(v).ok().and_then(|v| pixels.get(u, v)) {
                Some(p) => (p, (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()),
                None => ([0.0; 3], 0.0),
            }
        };
        (0..grid.pixel_count())
            .map(|i| {
                let (u, v) = ((i % grid.width) as isize, (i / grid.width) as isize);
                normal_at(
                    at(u, v),
                    [at(u - 1, v), at(u + 1, v), at(u, v - 1), at(u, v + 1)],
                    max_relative_jump,
                )
            })
            .collect()
    }

    /// Every instruction set gives the reference's normals bit for bit, on grids whose
    /// width is and is not a multiple of the group and block sizes.
    #[test]
    fn every_isa_equals_the_per_pixel_reference() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        for grid in [
            Grid::HI,
            Grid::LO,
            Grid {
                width: 13,
                height: 5,
            },
        ] {
            let mut pixels = PixelPoints::new(grid);
            pixels.fill(|i| {
                let d = grid.pixel_centre_direction(i % grid.width, i / grid.width);
                let range = 2.0 + 0.3 * f64::from(next()) + if next() < 0.1 { 3.0 } else { 0.0 };
                (next() > 0.15).then(|| d.map(|c| (c * range) as f32))
            });
            let expected = reference_normals(&pixels, 0.1);
            let expected_filled = expected.iter().filter(|n| **n != [0.0; 3]).count();
            assert!(expected_filled > grid.pixel_count() / 4, "{grid:?}");
            for isa in Isa::all_available() {
                let mut normals = vec![[7.0; 3]; grid.pixel_count()];
                let filled = normals_of_rows(isa, &pixels, 0.1, &mut normals);
                assert_eq!(filled, expected_filled, "{isa:?} {grid:?}");
                let bits =
                    |n: &[[f32; 3]]| n.iter().map(|c| c.map(f32::to_bits)).collect::<Vec<_>>();
                assert_eq!(bits(&normals), bits(&expected), "{isa:?} {grid:?}");
            }
        }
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
