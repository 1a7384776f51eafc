//! Voxel-map benchmark: 100 scans of 20 000 points along a 100 m tunnel; per scan, time
//! `insert` of the scan and `knn(k = 5)` for 20 000 queries, and print p50/p99 in ms.
//!
//! Run: `cargo bench -p aeos-lio --bench voxel_map`

use aeos_lio::voxel_map::{VoxelMap, VoxelMapConfig};
use aeos_testkit::{Percentiles, TestRng};
use glam::DVec3;
use std::time::Instant;

const SCANS: usize = 100;
const POINTS_PER_SCAN: usize = 20_000;
const PATH_LENGTH: f64 = 100.0;
const TUNNEL_RADIUS: f64 = 3.0;
const SENSOR_RANGE: f64 = 20.0;

/// One scan of a tunnel wall (radius 3 m about the x axis, a gently curving centreline)
/// seen from x = `pos_x`, with 2 cm range noise.
fn tunnel_scan(rng: &mut TestRng, pos_x: f64, out: &mut Vec<DVec3>) {
    out.clear();
    for _ in 0..POINTS_PER_SCAN {
        let x = pos_x + (rng.uniform() * 2.0 - 1.0) * SENSOR_RANGE;
        let theta = rng.uniform() * std::f64::consts::TAU;
        let r = TUNNEL_RADIUS + 0.02 * rng.normal() + 0.1 * (0.7 * x).sin();
        let cy = 0.5 * (0.05 * x).sin();
        out.push(DVec3::new(x, cy + r * theta.cos(), r * theta.sin()));
    }
}

fn main() {
    let config = VoxelMapConfig::default();
    let mut map = VoxelMap::new(config);
    let mut rng = TestRng::new(0x1234_5678_9abc_def1);
    let mut scan = Vec::with_capacity(POINTS_PER_SCAN);
    let mut queries = Vec::with_capacity(POINTS_PER_SCAN);
    let mut out = Vec::with_capacity(5);
    let mut insert_ms = Vec::with_capacity(SCANS);
    let mut knn_ms = Vec::with_capacity(SCANS);
    let mut found_total = 0usize;
    let mut checksum = 0.0;

    for s in 0..SCANS {
        let pos_x = PATH_LENGTH * s as f64 / (SCANS - 1) as f64;
        // Queries: the next scan's points before they are inserted (as the odometry does).
        tunnel_scan(&mut rng, pos_x, &mut queries);
        if s > 0 {
            let t = Instant::now();
            for &q in &queries {
                map.knn(q, 5, 1.0, &mut out);
                found_total += out.len();
                if let Some(e) = out.first() {
                    checksum += e.0;
                }
            }
            knn_ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
        tunnel_scan(&mut rng, pos_x, &mut scan);
        let t = Instant::now();
        map.insert(&scan);
        insert_ms.push(t.elapsed().as_secs_f64() * 1e3);
    }

    let knn_runs = knn_ms.len();
    let insert = Percentiles::from_ms(insert_ms).ms();
    let knn = Percentiles::from_ms(knn_ms).ms();
    println!(
        "voxel_map: {SCANS} scans x {POINTS_PER_SCAN} points, voxel {} m, final {} voxels / {} points",
        config.voxel_size,
        map.voxel_count(),
        map.point_count()
    );
    println!(
        "insert {POINTS_PER_SCAN} pts/scan: p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms",
        insert.p50, insert.p99, insert.max
    );
    println!(
        "knn k=5 r=1.0 m, {POINTS_PER_SCAN} queries/scan: p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms  (mean {:.2} found/query, checksum {checksum:.3})",
        knn.p50,
        knn.p99,
        knn.max,
        found_total as f64 / (knn_runs * POINTS_PER_SCAN) as f64
    );
}
