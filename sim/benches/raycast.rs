//! Ray-casting benchmark: per-scan latency of 20,000 LiDAR rays against three scenes (a
//! 2 km tunnel mesh of ~1M triangles, a forest of cylinders and spheres over a ground
//! plane, a 155k-disk surfel map), single-threaded and on 2 rayon threads.
//!
//! `cargo bench -p aeos-sim --bench raycast`

use aeos_sim::raycast::{Geometry, Hit, Primitive};
use aeos_sim::SimRng;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::TAU;
use std::time::{Duration, Instant};

const RAYS: usize = 20_000;
const SCANS: usize = 50;
const MIN_RANGE: f64 = 0.1;
const MAX_RANGE: f64 = 100.0;
/// Rays per rayon task.
const CHUNK: usize = 1000;

/// A straight tube of radius 5 m along x from 0 to 2000 m: 64 segments around, rings
/// every 0.25 m, two triangles per quad.
fn tunnel() -> Vec<Primitive> {
    let (around, rings, spacing, r) = (64usize, 8000usize, 0.25, 5.0);
    let ring: Vec<(f64, f64)> = (0..around)
        .map(|k| {
            let phi = TAU * k as f64 / around as f64;
            (r * phi.cos(), r * phi.sin())
        })
        .collect();
    let v = |i: usize, k: usize| {
        let (y, z) = ring[k % around];
        DVec3::new(i as f64 * spacing, y, z)
    };
    let mut prims = Vec::with_capacity(rings * around * 2);
    for i in 0..rings {
        for k in 0..around {
            let (a, b, c, d) = (v(i, k), v(i + 1, k), v(i + 1, k + 1), v(i, k + 1));
            prims.push(Primitive::Triangle { a, b, c });
            prims.push(Primitive::Triangle { a, b: c, c: d });
        }
    }
    prims
}

/// 2000 trunks (open cylinders) and 500 canopy spheres on a 200 m x 200 m plot.
fn forest(rng: &mut SimRng) -> Vec<Primitive> {
    let mut prims = Vec::new();
    let mut tops = Vec::new();
    for _ in 0..2000 {
        let (x, y) = (rng.range(-100.0, 100.0), rng.range(-100.0, 100.0));
        let h = rng.range(6.0, 15.0);
        prims.push(Primitive::Cylinder {
            a: DVec3::new(x, y, -0.2),
            b: DVec3::new(x, y, h),
            radius: rng.range(0.1, 0.4),
        });
        tops.push(DVec3::new(x, y, h));
    }
    for top in tops.iter().step_by(4) {
        prims.push(Primitive::Sphere {
            center: *top + DVec3::new(0.0, 0.0, rng.range(0.5, 1.5)),
            radius: rng.range(1.5, 3.5),
        });
    }
    prims
}

/// 155k surfels of radius 0.15 m scattered on the walls of a 100 x 60 x 20 m box.
fn surfel_box(rng: &mut SimRng) -> Vec<Primitive> {
    let size = DVec3::new(100.0, 60.0, 20.0);
    // (fixed axis, at max side?, area)
    let walls: Vec<(usize, bool, f64)> = (0..3)
        .flat_map(|a| {
            let area = size[(a + 1) % 3] * size[(a + 2) % 3];
            [(a, false, area), (a, true, area)]
        })
        .collect();
    let total: f64 = walls.iter().map(|w| w.2).sum();
    (0..155_000)
        .map(|_| {
            let mut pick = rng.range(0.0, total);
            let &(axis, high, _) = walls
                .iter()
                .find(|w| {
                    pick -= w.2;
                    pick < 0.0
                })
                .unwrap_or(&walls[5]);
            let mut center = DVec3::new(
                rng.range(0.0, size.x),
                rng.range(0.0, size.y),
                rng.range(0.0, size.z),
            );
            center[axis] = if high { size[axis] } else { 0.0 };
            let mut normal = DVec3::ZERO;
            normal[axis] = if high { -1.0 } else { 1.0 };
            Primitive::Disk {
                center,
                normal,
                radius: 0.15,
            }
        })
        .collect()
}

/// Directions over the sphere: 200 azimuth columns of 100 rows (uniform in z, jittered),
/// in sweep order like a spinning LiDAR, rotated by a per-scan azimuth offset.
fn directions(rng: &mut SimRng, shuffled: bool) -> Vec<DVec3> {
    let (cols, rows) = (200, RAYS / 200);
    let offset = rng.range(0.0, TAU);
    let mut dirs = Vec::with_capacity(RAYS);
    for c in 0..cols {
        for r in 0..rows {
            let phi = offset + TAU * (c as f64 + rng.uniform()) / cols as f64;
            let z = -1.0 + 2.0 * (r as f64 + rng.uniform()) / rows as f64;
            let s = (1.0 - z * z).sqrt();
            dirs.push(DVec3::new(s * phi.cos(), s * phi.sin(), z));
        }
    }
    if shuffled {
        for i in (1..dirs.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            dirs.swap(i, j);
        }
    }
    dirs
}

struct Stats {
    p50: f64,
    p99: f64,
    max: f64,
}

fn stats(mut samples: Vec<Duration>) -> Stats {
    samples.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let at = |q: f64| {
        ms(samples[((q * samples.len() as f64).ceil() as usize).clamp(1, samples.len()) - 1])
    };
    Stats {
        p50: at(0.5),
        p99: at(0.99),
        max: ms(*samples.last().expect("samples")),
    }
}

/// Runs SCANS scans, the origin advancing by `step` per scan; returns per-scan times and
/// (hit fraction, mean range).
fn run(
    g: &Geometry,
    start: DVec3,
    step: DVec3,
    shuffled: bool,
    pool: Option<&rayon::ThreadPool>,
) -> (Stats, f64, f64) {
    let mut rng = SimRng::new(42);
    let mut rays = Vec::with_capacity(RAYS);
    let mut out: Vec<Option<Hit>> = Vec::with_capacity(RAYS);
    let mut times = Vec::with_capacity(SCANS);
    let (mut hits, mut range_sum) = (0usize, 0.0);
    for scan in 0..=SCANS {
        let origin = start + step * scan as f64;
        rays.clear();
        rays.extend(
            directions(&mut rng, shuffled)
                .into_iter()
                .map(|d| (origin, d)),
        );
        let t = Instant::now();
        match pool {
            None => g.cast_many(&rays, MIN_RANGE, MAX_RANGE, &mut out),
            Some(pool) => {
                out.clear();
                out.resize(RAYS, None);
                pool.install(|| {
                    out.par_chunks_mut(CHUNK)
                        .zip(rays.par_chunks(CHUNK))
                        .for_each_init(
                            || Vec::with_capacity(CHUNK),
                            |buf, (o, r)| {
                                g.cast_many(r, MIN_RANGE, MAX_RANGE, buf);
                                o.copy_from_slice(buf);
                            },
                        )
                });
            }
        }
        let elapsed = t.elapsed();
        if scan == 0 {
            continue; // warm-up
        }
        times.push(elapsed);
        for h in out.iter().flatten() {
            hits += 1;
            range_sum += h.range;
        }
    }
    let n = (SCANS * RAYS) as f64;
    (
        stats(times),
        hits as f64 / n,
        range_sum / hits.max(1) as f64,
    )
}

fn main() {
    let mut rng = SimRng::new(7);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("rayon pool");

    type Scene = (
        &'static str,
        Vec<Primitive>,
        Vec<(DVec3, DVec3)>,
        DVec3,
        DVec3,
    );
    let scenes: Vec<Scene> = vec![
        (
            "tunnel 2 km",
            tunnel(),
            vec![],
            DVec3::new(1000.0, 0.5, -1.0),
            DVec3::new(0.7, 0.0, 0.0),
        ),
        (
            "forest",
            forest(&mut rng),
            vec![(DVec3::ZERO, DVec3::Z)],
            DVec3::new(-20.0, 0.3, 2.0),
            DVec3::new(0.27, 0.05, 0.0),
        ),
        (
            "surfel box",
            surfel_box(&mut rng),
            vec![],
            DVec3::new(30.0, 30.0, 10.0),
            DVec3::new(0.22, 0.02, 0.01),
        ),
    ];

    println!(
        "ray casting: {RAYS} rays per scan, {SCANS} scans, ranges ({MIN_RANGE}, {MAX_RANGE}] m, \
         rayon pool for the build: {} threads",
        rayon::current_num_threads()
    );
    println!(
        "{:<12} {:>9} {:>9} | {:<22} {:>7} {:>7} {:>7} {:>7} | {:>5} {:>7}",
        "scene",
        "prims",
        "build s",
        "mode",
        "p50 ms",
        "p99 ms",
        "max ms",
        "ns/ray",
        "hit%",
        "mean m"
    );
    for (name, prims, planes, start, step) in scenes {
        let n = prims.len();
        let t = Instant::now();
        let g = Geometry::with_planes(prims, planes).expect("valid scene");
        let build = t.elapsed().as_secs_f64();
        for (mode, shuffled, pool) in [
            ("1 thread, sweep order", false, None),
            ("1 thread, random order", true, None),
            ("2 threads, sweep order", false, Some(&pool)),
            ("2 threads, random order", true, Some(&pool)),
        ] {
            let (s, hit_fraction, mean_range) = run(&g, start, step, shuffled, pool);
            println!(
                "{:<12} {:>9} {:>9.3} | {:<22} {:>7.3} {:>7.3} {:>7.3} {:>7.0} | {:>5.1} {:>7.2}",
                name,
                n,
                build,
                mode,
                s.p50,
                s.p99,
                s.max,
                s.p50 * 1e6 / RAYS as f64,
                hit_fraction * 100.0,
                mean_range
            );
        }
    }
}
