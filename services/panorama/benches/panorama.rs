//! Panorama benchmark: a local map of 10 scans x 12 000 points of a curving tunnel (radius
//! 3 m, 2 cm noise) seen from a body flying along it; per build, time the high- and
//! low-resolution projections, the normals, and the whole `PanoramaBuilder::build`, and
//! print p50/p99/max in ms. The stages are timed on their own, on the builder's data:
//! "spherical" (to the body frame and the angles, shared by both grids), "projection hi"
//! (binning, depth, and the pixels' points for the normals), "projection lo" (binning and
//! depth), "normals".
//!
//! The local map's settings are pinned here (a 1 s window of whole scans, 120 000 points),
//! not taken from `PanoramaConfig::default()`, so that results stay comparable when the
//! defaults change.
//!
//! Run: `cargo bench -p aeos-panorama --bench panorama`

use std::time::Instant;

use aeos_panorama::{
    estimate_normals, project, write_depth, BodyFromWorld, Grid, Nearest, PanoramaBuilder,
    PanoramaConfig, PixelPoints, SphericalPoints,
};
use aeos_testkit::{Percentiles, TestRng};
use aeos_types::{Panorama, RegisteredScan, RigidTransform, WorldPoint};
use glam::{DQuat, DVec3};

const SCANS_IN_MAP: usize = 10;
const POINTS_PER_SCAN: usize = 12_000;
const BUILDS: usize = 400;
const TUNNEL_RADIUS: f64 = 3.0;
const SENSOR_RANGE: f64 = 30.0;
const SPEED: f64 = 2.0;
const SCAN_PERIOD_NS: u64 = 100_000_000;

/// Centre of the tunnel's cross-section at `x` (a gentle S-curve).
fn centreline(x: f64) -> DVec3 {
    DVec3::new(x, 0.8 * (0.05 * x).sin(), 0.2 * (0.03 * x).sin())
}

fn body_pose(scan: usize) -> (DVec3, DQuat) {
    let x = SPEED * scan as f64 * SCAN_PERIOD_NS as f64 * 1e-9;
    let heading = (0.8 * 0.05 * (0.05 * x).cos()).atan();
    (
        centreline(x) + DVec3::new(0.0, 0.3, -0.4),
        DQuat::from_rotation_z(heading),
    )
}

/// One scan: rays in random directions from the body hitting the tunnel wall (a cylinder
/// about the local centreline, the hit found by marching), with 2 cm range noise.
fn tunnel_scan(rng: &mut TestRng, index: usize, scan: &mut RegisteredScan) {
    let (origin, _) = body_pose(index);
    scan.time_ns = index as u64 * SCAN_PERIOD_NS;
    let mut len = 0;
    while len < POINTS_PER_SCAN {
        let z = 2.0 * rng.uniform() - 1.0;
        let phi = std::f64::consts::TAU * rng.uniform();
        let s = (1.0 - z * z).sqrt();
        let direction = DVec3::new(s * phi.cos(), s * phi.sin(), z);
        let mut t = 0.0;
        let hit = loop {
            t += 0.02;
            if t > SENSOR_RANGE {
                break None;
            }
            let p = origin + direction * t;
            let offset = p - centreline(p.x);
            if offset.y.hypot(offset.z) >= TUNNEL_RADIUS + 0.1 * (0.7 * p.x).sin() {
                break Some(p);
            }
        };
        let Some(p) = hit else { continue };
        let p = p + direction * 0.02 * rng.normal();
        scan.points[len] = WorldPoint {
            x: p.x as f32,
            y: p.y as f32,
            z: p.z as f32,
            intensity: 1.0,
        };
        len += 1;
    }
    scan.len = len as u32;
}

fn percentiles(name: &str, samples: &[f64]) {
    let s = Percentiles::from_ms(samples.iter().copied()).ms();
    println!(
        "{name:<26} min {:.3} ms  p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms",
        s.min, s.p50, s.p99, s.max
    );
}

fn main() {
    let config = PanoramaConfig {
        time_window_s: 1.0,
        max_points: SCANS_IN_MAP * POINTS_PER_SCAN,
        max_scans: 64,
        point_stride: 1,
        ..PanoramaConfig::default()
    };
    let mut builder = PanoramaBuilder::new(config.clone()).expect("default config is valid");
    let mut rng = TestRng::new(0x1234_5678_9abc_def1);
    let mut scan = bytemuck::zeroed_box::<RegisteredScan>();
    let mut panorama = bytemuck::zeroed_box::<Panorama>();

    // The stages on their own, on the same data as the builder.
    let mut spherical = SphericalPoints::with_capacity(config.max_points);
    let mut nearest_hi = vec![Nearest::EMPTY; Grid::HI.pixel_count()];
    let mut nearest_lo = vec![Nearest::EMPTY; Grid::LO.pixel_count()];
    let mut pixel_points = PixelPoints::new(Grid::HI);
    let mut depth_hi = vec![0.0; Grid::HI.pixel_count()];
    let mut depth_lo = vec![0.0; Grid::LO.pixel_count()];
    let mut normals = vec![[0.0; 3]; Grid::HI.pixel_count()];

    let (mut transform_ms, mut hi_ms, mut lo_ms, mut normals_ms, mut build_ms) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut points_used, mut filled_hi, mut normals_filled) = (0, 0, 0);
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;

    for index in 0..BUILDS + SCANS_IN_MAP {
        tunnel_scan(&mut rng, index, &mut scan);
        builder.push_scan(&scan);
        if index + 1 < SCANS_IN_MAP {
            continue;
        }
        let (position, orientation) = body_pose(index);
        let world_from_body = RigidTransform::new(orientation, position);

        let t = Instant::now();
        let stats = builder
            .build(&world_from_body, scan.time_ns, &mut panorama)
            .expect("valid pose");
        build_ms.push(ms(t));
        points_used = stats.points_used;
        filled_hi = stats.pixels_filled_hi;
        normals_filled = stats.normals_filled;

        let t = Instant::now();
        spherical.clear();
        let body_from_world = BodyFromWorld::inverse_of(position, orientation);
        let map = builder.local_map();
        let (older, newer) = map.points_in_world();
        spherical.extend_from_world(older, &body_from_world, config.min_range_m);
        spherical.extend_from_world(newer, &body_from_world, config.min_range_m);
        transform_ms.push(ms(t));

        let t = Instant::now();
        project(&spherical, Grid::HI, &mut nearest_hi).expect("sized");
        write_depth(Grid::HI, &nearest_hi, &mut depth_hi).expect("sized");
        pixel_points.fill_from_nearest(&nearest_hi).expect("sized");
        hi_ms.push(ms(t));

        let t = Instant::now();
        project(&spherical, Grid::LO, &mut nearest_lo).expect("sized");
        write_depth(Grid::LO, &nearest_lo, &mut depth_lo).expect("sized");
        lo_ms.push(ms(t));

        let t = Instant::now();
        estimate_normals(&pixel_points, config.normal_max_relative_jump, &mut normals)
            .expect("sized");
        normals_ms.push(ms(t));

        assert_eq!(
            depth_hi[..],
            panorama.depth_hi[..],
            "stages and builder agree"
        );
        assert_eq!(
            normals[..],
            panorama.normal_hi[..],
            "stages and builder agree"
        );
    }

    println!(
        "panorama: {} builds from {SCANS_IN_MAP} scans x {POINTS_PER_SCAN} points of a tunnel \
         ({points_used} points used, {filled_hi} hi pixels filled, {normals_filled} normals)",
        build_ms.len()
    );
    percentiles("spherical (both grids)", &transform_ms);
    percentiles("projection hi (360x180)", &hi_ms);
    percentiles("projection lo (80x40)", &lo_ms);
    percentiles("normals hi", &normals_ms);
    percentiles("whole build", &build_ms);
}
