//! The panorama of an analytic room, an axis-aligned box [0, 8] x [0, 6] x [0, 3] m seen by
//! a LiDAR at the body, checked pixel by pixel against geometry and against a brute-force
//! f64 projection of the same points.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use aeos_panorama::{Grid, PanoramaBuilder, PanoramaConfig, FAST_ATAN2_MAX_ERROR};
use aeos_testkit::{unit_vector, TestRng};
use aeos_types::{Panorama, RegisteredScan, RigidTransform, WorldPoint, SCAN_MAX_POINTS};
use glam::{DQuat, DVec3};

const ROOM_MAX: [f64; 3] = [8.0, 6.0, 3.0];
const RAYS: usize = 1_200_000;
/// Position error of f32 world points and the f32 body transform, metres.
const POSITION_NOISE_M: f64 = 4e-6;
/// Range tolerance, metres: f32 rounding of ranges of at most 10 m.
const RANGE_TOLERANCE_M: f64 = 2e-5;

/// Distance from `origin` (inside the room) along unit `direction` to the wall, and which
/// wall: 2 * axis, + 1 for the far wall.
fn hit_wall(origin: DVec3, direction: DVec3) -> (f64, usize) {
    let mut best = (f64::INFINITY, 0);
    for axis in 0..3 {
        let d = direction[axis];
        let (t, wall) = if d > 0.0 {
            ((ROOM_MAX[axis] - origin[axis]) / d, 2 * axis + 1)
        } else if d < 0.0 {
            (-origin[axis] / d, 2 * axis)
        } else {
            continue;
        };
        if t < best.0 {
            best = (t, wall);
        }
    }
    best
}

/// The wall's normal pointing into the room.
fn inward_normal(wall: usize) -> DVec3 {
    let mut n = DVec3::ZERO;
    n[wall / 2] = if wall.is_multiple_of(2) { 1.0 } else { -1.0 };
    n
}

fn direction_in_body(azimuth: f64, elevation: f64) -> DVec3 {
    DVec3::new(
        elevation.cos() * azimuth.cos(),
        elevation.cos() * azimuth.sin(),
        elevation.sin(),
    )
}

/// Wall points hit by rays in uniformly random directions from `position`, as f32.
fn room_scan_points(position: DVec3, seed: u64) -> Vec<[f32; 3]> {
    let mut rng = TestRng::new(seed);
    (0..RAYS)
        .map(|_| {
            let d = DVec3::from_array(unit_vector(&mut rng));
            let (t, _) = hit_wall(position, d);
            (position + d * t).as_vec3().to_array()
        })
        .collect()
}

/// Per pixel: the shortest range of the points that fall only in this pixel (`inner`), and
/// of the points that might fall in it given the arctangent and rounding errors (`outer`).
/// The stored shortest range must lie between the two.
struct BruteForce {
    inner: Vec<f64>,
    outer: Vec<f64>,
}

fn brute_force(
    grid: Grid,
    points_in_world: &[[f32; 3]],
    position: DVec3,
    orientation: DQuat,
) -> BruteForce {
    let mut result = BruteForce {
        inner: vec![f64::INFINITY; grid.pixel_count()],
        outer: vec![f64::INFINITY; grid.pixel_count()],
    };
    let column_rad = TAU / grid.width as f64;
    let row_rad = PI / grid.height as f64;
    let angle_error = f64::from(FAST_ATAN2_MAX_ERROR);
    for p in points_in_world {
        let p =
            orientation.inverse() * (DVec3::new(p[0].into(), p[1].into(), p[2].into()) - position);
        let range = p.length();
        let horizontal = (p.x * p.x + p.y * p.y).sqrt();
        let u = (PI + p.y.atan2(p.x)) / column_rad;
        let v = (FRAC_PI_2 - (p.z / range).asin()) / row_rad;
        let tolerance_u = (angle_error + POSITION_NOISE_M / horizontal) / column_rad;
        let tolerance_v = (angle_error + POSITION_NOISE_M / range) / row_rad;
        let mut columns = [u - tolerance_u, u + tolerance_u].map(|c| c.floor() as i64);
        // Next to the pole the azimuth is uncertain: any column of the row.
        if columns[1] - columns[0] >= grid.width as i64 {
            columns = [0, grid.width as i64 - 1];
        }
        let rows = [v - tolerance_v, v + tolerance_v]
            .map(|r| (r.floor() as i64).clamp(0, grid.height as i64 - 1));
        let unambiguous = columns[0] == columns[1] && rows[0] == rows[1];
        for row in rows[0]..=rows[1] {
            for column in columns[0]..=columns[1] {
                let column = column.rem_euclid(grid.width as i64);
                let pixel = row as usize * grid.width + column as usize;
                result.outer[pixel] = result.outer[pixel].min(range);
                if unambiguous {
                    result.inner[pixel] = result.inner[pixel].min(range);
                }
            }
        }
    }
    result
}

/// Min and max of the wall range over directions sampled densely in the region
/// `[u0, u1] x [v0, v1]` (fractional pixels), and whether one wall covers it all.
fn wall_range_over(
    grid: Grid,
    [u0, u1]: [f64; 2],
    [v0, v1]: [f64; 2],
    position: DVec3,
    orientation: DQuat,
    samples: usize,
) -> (f64, f64, Option<usize>) {
    let (mut min, mut max, mut wall) = (f64::INFINITY, 0.0f64, None);
    let mut one_wall = true;
    for i in 0..=samples {
        let elevation = grid
            .elevation_at(v0 + (v1 - v0) * i as f64 / samples as f64)
            .clamp(-FRAC_PI_2, FRAC_PI_2);
        for j in 0..=samples {
            let azimuth = grid.azimuth_at(u0 + (u1 - u0) * j as f64 / samples as f64);
            let direction = orientation * direction_in_body(azimuth, elevation);
            let (range, hit) = hit_wall(position, direction);
            min = min.min(range);
            max = max.max(range);
            one_wall &= wall.is_none_or(|w| w == hit);
            wall = Some(hit);
        }
    }
    (min, max, wall.filter(|_| one_wall))
}

fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.normalize()
        .dot(b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

fn build_room_panorama(
    position: DVec3,
    orientation: DQuat,
    seed: u64,
) -> (Vec<[f32; 3]>, Box<Panorama>) {
    let points = room_scan_points(position, seed);
    let config = PanoramaConfig {
        max_points: RAYS,
        max_scans: RAYS / SCAN_MAX_POINTS + 1,
        // Every ray's point is checked, whatever the default stride.
        point_stride: 1,
        ..Default::default()
    };
    let mut builder = PanoramaBuilder::new(config).expect("valid config");
    let mut scan = bytemuck::zeroed_box::<RegisteredScan>();
    scan.time_ns = 5_000_000_000;
    for chunk in points.chunks(SCAN_MAX_POINTS) {
        scan.len = chunk.len() as u32;
        for (slot, p) in scan.points.iter_mut().zip(chunk) {
            *slot = WorldPoint {
                x: p[0],
                y: p[1],
                z: p[2],
                intensity: 1.0,
            };
        }
        assert_eq!(builder.push_scan(&scan).accepted_points, chunk.len());
    }
    let mut panorama = bytemuck::zeroed_box::<Panorama>();
    let stats = builder
        .build(
            &RigidTransform::new(orientation, position),
            scan.time_ns,
            &mut panorama,
        )
        .expect("valid pose");
    assert_eq!(stats.points_in_map, RAYS);
    assert_eq!(stats.points_used, RAYS);
    (points, panorama)
}

/// Every filled pixel's depth lies within the wall ranges over its bin and between the
/// brute-force bounds; pixels any point falls in unambiguously are filled. Returns the
/// filled fraction (1.2M rays leave about 2 % of the high-resolution pixels, the small ones
/// near the poles, empty).
fn check_depth(
    grid: Grid,
    depth: &[f32],
    points: &[[f32; 3]],
    position: DVec3,
    orientation: DQuat,
    samples: usize,
) -> f64 {
    let expected = brute_force(grid, points, position, orientation);
    let angle_error = f64::from(FAST_ATAN2_MAX_ERROR) + 1e-6;
    let dilate_u = angle_error * grid.width as f64 / TAU;
    let dilate_v = angle_error * grid.height as f64 / PI;
    let mut filled = 0;
    for v in 0..grid.height {
        for u in 0..grid.width {
            let pixel = v * grid.width + u;
            let stored = f64::from(depth[pixel]);
            if stored == 0.0 {
                assert!(
                    expected.inner[pixel].is_infinite(),
                    "{grid:?} ({u}, {v}) empty but a point falls in it"
                );
                continue;
            }
            filled += 1;
            let (lower, upper) = (expected.outer[pixel], expected.inner[pixel]);
            assert!(
                stored >= lower - RANGE_TOLERANCE_M && stored <= upper + RANGE_TOLERANCE_M,
                "{grid:?} ({u}, {v}): stored {stored} outside brute force [{lower}, {upper}]"
            );
            let (u, v) = (u as f64, v as f64);
            let (min, max, _) = wall_range_over(
                grid,
                [u - dilate_u, u + 1.0 + dilate_u],
                [v - dilate_v, v + 1.0 + dilate_v],
                position,
                orientation,
                samples,
            );
            assert!(
                stored >= min - RANGE_TOLERANCE_M && stored <= max + RANGE_TOLERANCE_M,
                "{grid:?} ({u}, {v}): stored {stored} outside the bin's wall ranges [{min}, {max}]"
            );
        }
    }
    filled as f64 / grid.pixel_count() as f64
}

/// On pixels whose neighbourhood sees one wall, the normal is that wall's (in the body
/// frame) within 1 degree. Returns (max error in degrees, fraction of such pixels with a normal).
fn check_normals(panorama: &Panorama, position: DVec3, orientation: DQuat) -> (f64, f64) {
    let grid = Grid::HI;
    let (mut max_error, mut interior, mut with_normal) = (0.0f64, 0, 0);
    for v in 0..grid.height {
        for u in 0..grid.width {
            let pixel = v * grid.width + u;
            let normal = DVec3::from_array(panorama.normal_hi[pixel].map(f64::from));
            if panorama.depth_hi[pixel] == 0.0 {
                assert_eq!(normal, DVec3::ZERO, "({u}, {v}): normal without depth");
                continue;
            }
            if normal != DVec3::ZERO {
                assert!(
                    (normal.length() - 1.0).abs() < 1e-5,
                    "({u}, {v}): normal not unit"
                );
                let point = grid.pixel_centre_direction(u, v);
                assert!(
                    normal.dot(DVec3::from_array(point)) < 0.0,
                    "({u}, {v}): normal faces away"
                );
            }
            let (u0, v0) = (u as f64, v as f64);
            let (_, _, wall) = wall_range_over(
                grid,
                [u0 - 1.1, u0 + 2.1],
                [v0 - 1.1, v0 + 2.1],
                position,
                orientation,
                12,
            );
            let Some(wall) = wall else { continue };
            interior += 1;
            if normal == DVec3::ZERO {
                continue;
            }
            with_normal += 1;
            let expected = orientation.inverse() * inward_normal(wall);
            let error = angle_deg(normal, expected);
            assert!(
                error < 1.0,
                "({u}, {v}) wall {wall}: normal {normal} vs {expected}, {error} deg"
            );
            max_error = max_error.max(error);
        }
    }
    (max_error, with_normal as f64 / interior as f64)
}

fn check_room(position: DVec3, orientation: DQuat, seed: u64) {
    let (points, panorama) = build_room_panorama(position, orientation, seed);
    let hi_filled = check_depth(
        Grid::HI,
        &panorama.depth_hi,
        &points,
        position,
        orientation,
        12,
    );
    let lo_filled = check_depth(
        Grid::LO,
        &panorama.depth_lo,
        &points,
        position,
        orientation,
        40,
    );
    let (max_normal_error, normal_fraction) = check_normals(&panorama, position, orientation);
    eprintln!(
        "room at {position}: hi {:.1} % filled, lo {:.1} %, normals on {:.1} % of one-wall pixels, max error {max_normal_error:.4} deg",
        100.0 * hi_filled,
        100.0 * lo_filled,
        100.0 * normal_fraction
    );
    assert!(hi_filled > 0.97, "hi filled {hi_filled}");
    assert_eq!(lo_filled, 1.0);
    assert!(
        normal_fraction > 0.95,
        "normals on {normal_fraction} of one-wall pixels"
    );
    assert_eq!(panorama.body_position, position.to_array());
}

#[test]
fn room_off_centre_identity_orientation() {
    check_room(DVec3::new(2.5, 3.7, 1.2), DQuat::IDENTITY, 1);
}

#[test]
fn room_off_centre_yawed() {
    check_room(
        DVec3::new(2.5, 3.7, 1.2),
        DQuat::from_rotation_z(37f64.to_radians()),
        2,
    );
}

#[test]
fn room_near_a_corner_yawed_pitched_and_rolled() {
    let orientation = DQuat::from_rotation_z(-120f64.to_radians())
        * DQuat::from_rotation_y(10f64.to_radians())
        * DQuat::from_rotation_x(-5f64.to_radians());
    check_room(DVec3::new(5.9, 1.6, 2.1), orientation, 3);
}
