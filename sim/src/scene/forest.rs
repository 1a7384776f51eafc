//! A forest: ground, trunks, canopy and shrubs, with a meandering flight path among them.

use glam::DVec3;

use super::mesh::MeshBuilder;
use super::SceneParts;
use crate::raycast::Primitive;
use crate::SimRng;

const FLIGHT: f64 = 1.8;
const BAND: f64 = 40.0;

/// Distance from `p` to the polyline, in the horizontal plane.
fn distance_to_path(path: &[DVec3], p: DVec3) -> f64 {
    let flat = |v: DVec3| DVec3::new(v.x, v.y, 0.0);
    path.windows(2)
        .map(|w| {
            let (a, b, q) = (flat(w[0]), flat(w[1]), flat(p));
            let ab = b - a;
            let t = ((q - a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
            (a + ab * t - q).length()
        })
        .fold(f64::INFINITY, f64::min)
}

pub fn forest(rng: &mut SimRng, length: f64) -> SceneParts {
    let mut path = vec![DVec3::new(0.0, 0.0, FLIGHT)];
    let mut heading: f64 = 0.0;
    let step = 4.0;
    let mut s = 0.0;
    while s < length + 20.0 {
        heading += rng.range(-0.12, 0.12) - 0.02 * heading;
        let last = path[path.len() - 1];
        path.push(last + DVec3::new(heading.cos(), heading.sin(), 0.0) * step);
        s += step;
    }
    let (mut min, mut max) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in &path {
        min = min.min(*p);
        max = max.max(*p);
    }
    let mut mesh = MeshBuilder::default();
    // Sample trees over the path's bounding box and keep those within the band around it.
    let area = (max.x - min.x + 2.0 * BAND) * (max.y - min.y + 2.0 * BAND);
    let candidates = (area / 25.0) as usize;
    for _ in 0..candidates {
        let ground = DVec3::new(
            rng.range(min.x - BAND, max.x + BAND),
            rng.range(min.y - BAND, max.y + BAND),
            0.0,
        );
        let distance = distance_to_path(&path, ground);
        if !(1.8..BAND).contains(&distance) {
            continue;
        }
        let height = rng.range(7.0, 18.0);
        mesh.primitives.push(Primitive::Cylinder {
            a: ground,
            b: ground + DVec3::Z * height,
            radius: rng.range(0.1, 0.35),
        });
        let crown = rng.range(1.5, (height - FLIGHT - 2.0).min(4.0));
        mesh.primitives.push(Primitive::Sphere {
            center: ground + DVec3::Z * height,
            radius: crown,
        });
    }
    // Shrubs near the ground, clear of the flight line.
    for _ in 0..candidates / 2 {
        let ground = DVec3::new(
            rng.range(min.x - BAND, max.x + BAND),
            rng.range(min.y - BAND, max.y + BAND),
            0.0,
        );
        let distance = distance_to_path(&path, ground);
        if (2.5..BAND).contains(&distance) {
            mesh.primitives.push(Primitive::Sphere {
                center: ground,
                radius: rng.range(0.3, 0.9),
            });
        }
    }
    SceneParts {
        primitives: mesh.primitives,
        planes: vec![(DVec3::ZERO, DVec3::Z)],
        path,
    }
}
