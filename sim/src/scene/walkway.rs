//! A covered walkway: a roof on pillars over a path, open sides, buildings and trees around.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use glam::DVec3;

use super::mesh::MeshBuilder;
use super::SceneParts;
use crate::raycast::Primitive;
use crate::SimRng;

const ROOF: f64 = 4.0;
const FLIGHT: f64 = 1.8;
const HALF_WIDTH: f64 = 2.5;

pub fn walkway(rng: &mut SimRng, length: f64) -> SceneParts {
    // A zig-zag of straight runs with right-angle and oblique turns.
    let mut corners = vec![DVec3::new(0.0, 0.0, FLIGHT)];
    let mut heading: f64 = 0.0;
    let mut travelled = 0.0;
    while travelled < length + 20.0 {
        let run = rng.range(60.0, 140.0);
        let last = corners[corners.len() - 1];
        corners.push(last + DVec3::new(heading.cos(), heading.sin(), 0.0) * run);
        travelled += run;
        heading += [-FRAC_PI_2, FRAC_PI_2, -FRAC_PI_4, FRAC_PI_4][(rng.next_u64() % 4) as usize];
    }
    let mut mesh = MeshBuilder::default();
    for pair in corners.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let along = (b - a).normalize();
        let across = DVec3::Z.cross(along);
        let run = (b - a).length();
        // Roof over the run (slightly longer so corners are covered).
        let r = |s: f64, side: f64| a + along * s + across * side + DVec3::Z * (ROOF - FLIGHT);
        mesh.quad(
            r(-3.0, -HALF_WIDTH - 0.5),
            r(run + 3.0, -HALF_WIDTH - 0.5),
            r(run + 3.0, HALF_WIDTH + 0.5),
            r(-3.0, HALF_WIDTH + 0.5),
        );
        let mut s = 3.0;
        while s < run - 3.0 {
            for side in [-HALF_WIDTH, HALF_WIDTH] {
                let foot = a + along * s + across * side - DVec3::Z * FLIGHT;
                mesh.primitives.push(Primitive::Cylinder {
                    a: foot,
                    b: foot + DVec3::Z * ROOF,
                    radius: 0.15,
                });
            }
            // A handrail on one side every other bay.
            if (s / 6.0) as i64 % 2 == 0 {
                let c =
                    a + along * (s + 3.0) + across * (HALF_WIDTH - 0.1) - DVec3::Z * (FLIGHT - 1.0);
                mesh.oriented_box(c, along, across, DVec3::new(3.0, 0.03, 0.03));
            }
            s += 6.0;
        }
        // Buildings and trees beside the run, clear of the walkway.
        let mut s = 10.0;
        while s < run - 10.0 {
            let side = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            let offset = side * rng.range(9.0, 30.0);
            let ground = a + along * s + across * offset - DVec3::Z * FLIGHT;
            if rng.uniform() < 0.5 {
                let half = DVec3::new(
                    rng.range(4.0, 10.0),
                    rng.range(3.0, 6.0),
                    rng.range(4.0, 12.0),
                );
                mesh.oriented_box(ground + DVec3::Z * half.z, along, across, half);
            } else {
                let h = rng.range(5.0, 10.0);
                mesh.primitives.push(Primitive::Cylinder {
                    a: ground,
                    b: ground + DVec3::Z * h,
                    radius: rng.range(0.15, 0.35),
                });
                mesh.primitives.push(Primitive::Sphere {
                    center: ground + DVec3::Z * h,
                    radius: rng.range(1.5, 3.0),
                });
            }
            s += rng.range(12.0, 30.0);
        }
    }
    SceneParts {
        primitives: mesh.primitives,
        planes: vec![(DVec3::ZERO, DVec3::Z)],
        path: corners,
    }
}
