//! Natural underground spaces: a lava tube and a karst cave, as rough tubes.

use std::f64::consts::{PI, TAU};

use glam::DVec3;

use super::mesh::{stations_along, MeshBuilder, SmoothNoise};
use super::SceneParts;
use crate::raycast::Primitive;
use crate::SimRng;

/// A sinuous centre line of `length` metres, a point every 2 m; the heading swings by up to
/// `swing` radians with the given wavelength, gently enough that the tube never folds.
fn meander(rng: &mut SimRng, length: f64, swing: f64, wavelength: f64) -> Vec<DVec3> {
    let phases: Vec<f64> = (0..4).map(|_| rng.range(0.0, TAU)).collect();
    let mut points = Vec::new();
    let mut position = DVec3::ZERO;
    let step = 2.0;
    let mut s = 0.0;
    while s <= length + 20.0 {
        points.push(position);
        let heading = swing
            * (0.7 * (TAU * s / wavelength + phases[0]).cos()
                + 0.3 * (TAU * s / (0.43 * wavelength) + phases[1]).cos());
        let climb = 0.04 * (TAU * s / 150.0 + phases[2]).sin();
        position += DVec3::new(heading.cos(), heading.sin(), climb).normalize() * step;
        s += step;
    }
    points
}

/// Radius of a rough tube cross-section with a flat floor `floor` below the centre.
fn rough_radius(
    base: f64,
    roughness: f64,
    floor: f64,
    noise: &SmoothNoise,
    s: f64,
    phi: f64,
) -> f64 {
    let r = base * (1.0 + roughness * noise.at(s, phi));
    let down = -phi.sin();
    if down > 0.0 && r * down > floor {
        floor / down
    } else {
        r
    }
}

pub fn lava_tube(rng: &mut SimRng, length: f64) -> SceneParts {
    let centre = meander(rng, length, 0.7, 140.0);
    let noise = SmoothNoise::new(rng, &[3.0, 7.0, 19.0, 41.0], &[1.0, 2.0, 3.0, 5.0]);
    let floor_noise = SmoothNoise::new(rng, &[1.3, 2.9], &[0.0, 7.0]);
    let stations = stations_along(&centre, 0.75);
    let mut mesh = MeshBuilder::default();
    mesh.tube(
        &stations,
        48,
        |st, phi| {
            let base = 5.5 + 1.5 * noise.at(st.s * 0.1, 0.0);
            let floor = 2.4 + 0.12 * floor_noise.at(st.s, phi * 3.0);
            rough_radius(base, 0.22, floor, &noise, st.s, phi)
        },
        |_, _| false,
    );
    cap_ends(&mut mesh, &centre, 9.0);
    SceneParts {
        primitives: mesh.primitives,
        planes: Vec::new(),
        path: centre,
    }
}

pub fn cave(rng: &mut SimRng, length: f64) -> SceneParts {
    let centre = meander(rng, length, 0.9, 110.0);
    let noise = SmoothNoise::new(rng, &[1.5, 4.0, 9.0, 23.0], &[1.0, 2.0, 4.0, 6.0]);
    let chambers: Vec<f64> = (0..(length / 110.0) as usize)
        .map(|i| 60.0 + 110.0 * i as f64 + rng.range(-20.0, 20.0))
        .collect();
    let chamber = |s: f64| -> f64 {
        chambers
            .iter()
            .map(|&c| (-((s - c) / 14.0).powi(2)).exp())
            .sum::<f64>()
    };
    let stations = stations_along(&centre, 0.75);
    let mut mesh = MeshBuilder::default();
    mesh.tube(
        &stations,
        48,
        |st, phi| {
            let base = 3.6 * (1.0 + 1.3 * chamber(st.s));
            rough_radius(base, 0.3, 2.0 + 0.5 * chamber(st.s), &noise, st.s, phi)
        },
        |_, _| false,
    );
    // Pillars (stalagmite columns) at the sides of each chamber.
    for &c in &chambers {
        let Some(st) = stations
            .iter()
            .min_by(|a, b| (a.s - c).abs().total_cmp(&(b.s - c).abs()))
        else {
            continue;
        };
        for side in [-1.0, 1.0] {
            let offset = side * rng.range(3.5, 5.0);
            let foot = st.center + st.side * offset - DVec3::Z * 2.4;
            mesh.primitives.push(Primitive::Cylinder {
                a: foot,
                b: foot + DVec3::Z * 6.0,
                radius: rng.range(0.3, 0.7),
            });
        }
    }
    cap_ends(&mut mesh, &centre, 8.0);
    SceneParts {
        primitives: mesh.primitives,
        planes: Vec::new(),
        path: centre,
    }
}

/// Closes a tube's ends with disks so that no ray escapes to infinity.
fn cap_ends(mesh: &mut MeshBuilder, centre: &[DVec3], radius: f64) {
    if centre.len() < 2 {
        return;
    }
    let n = centre.len();
    for (end, inward) in [
        (centre[0], centre[1] - centre[0]),
        (centre[n - 1], centre[n - 2] - centre[n - 1]),
    ] {
        let normal = inward.normalize();
        mesh.primitives.push(Primitive::Disk {
            center: end - normal * 0.5,
            normal,
            radius: radius * 2.0,
        });
    }
    let _ = PI;
}
