//! Road tunnels: the km-scale, nearly featureless one and a short box-section one.

use std::f64::consts::TAU;

use glam::DVec3;

use super::mesh::{stations_along, MeshBuilder, Station};
use super::SceneParts;
use crate::raycast::Primitive;
use crate::SimRng;

/// A straight-ish line of `length` m along x with a gentle curve.
fn road_line(length: f64, curve_radius: f64) -> Vec<DVec3> {
    let mut points = Vec::new();
    let step = 5.0;
    let mut s = 0.0;
    while s <= length + 10.0 {
        let angle = s / curve_radius;
        points.push(DVec3::new(
            curve_radius * angle.sin(),
            curve_radius * (1.0 - angle.cos()),
            0.0,
        ));
        s += step;
    }
    points
}

/// Horseshoe section: an arch of `radius` around the flight line, road `floor` below it.
fn horseshoe(radius: f64, floor: f64, phi: f64) -> f64 {
    let down = -phi.sin();
    if down > 0.0 && radius * down > floor {
        floor / down
    } else {
        radius
    }
}

/// Rectangular section of half width `w` and half height `h` around the flight line.
pub(super) fn rectangle(w: f64, h: f64, phi: f64) -> f64 {
    let (c, s) = (phi.cos().abs(), phi.sin().abs());
    (w / c.max(1e-9)).min(h / s.max(1e-9))
}

fn station_at(stations: &[Station], s: f64) -> Option<&Station> {
    stations
        .iter()
        .min_by(|a, b| (a.s - s).abs().total_cmp(&(b.s - s).abs()))
}

pub fn long_road_tunnel(rng: &mut SimRng, length: f64) -> SceneParts {
    let line = road_line(length, 4000.0);
    let stations = stations_along(&line, 1.0);
    let passages: Vec<f64> = (1..)
        .map(|i| i as f64 * 500.0)
        .take_while(|&s| s < length - 20.0)
        .collect();
    let (radius, floor) = (5.5, 2.5);
    let mut mesh = MeshBuilder::default();
    mesh.tube(
        &stations,
        40,
        |_, phi| horseshoe(radius, floor, phi),
        |st, phi| {
            let phi = if phi > std::f64::consts::PI {
                phi - TAU
            } else {
                phi
            };
            passages.iter().any(|&p| (st.s - p).abs() < 2.0) && (-0.45..0.1).contains(&phi)
        },
    );
    // Cross-passages: a short box corridor to the side, closed at its far end.
    for &p in &passages {
        if let Some(st) = station_at(&stations, p) {
            let start = st.center + st.side * (radius - 0.3);
            let far = start + st.side * 15.0;
            let seg = stations_along(&[start, far], 1.0);
            mesh.tube(&seg, 16, |_, phi| rectangle(2.0, 2.0, phi), |_, _| false);
            mesh.primitives.push(Primitive::Disk {
                center: far,
                normal: -st.side,
                radius: 3.5,
            });
        }
    }
    // Emergency cabinets on the wall every 150 m, signs under the ceiling every 250 m.
    let mut s = 75.0;
    while s < length {
        if let Some(st) = station_at(&stations, s) {
            let side = if (s / 150.0) as i64 % 2 == 0 {
                1.0
            } else {
                -1.0
            };
            let wall = st.center + st.side * side * (radius - 0.4) - DVec3::Z * 1.2;
            mesh.oriented_box(wall, st.tangent, st.side, DVec3::new(0.6, 0.3, 1.0));
        }
        s += 150.0;
    }
    let mut s = 120.0;
    while s < length {
        if let Some(st) = station_at(&stations, s) {
            let centre = st.center + DVec3::Z * 3.6 + st.side * rng.range(-1.0, 1.0);
            mesh.oriented_box(centre, st.tangent, st.side, DVec3::new(0.1, 1.6, 0.6));
        }
        s += 250.0;
    }
    end_walls(&mut mesh, &line, 7.0);
    SceneParts {
        primitives: mesh.primitives,
        planes: Vec::new(),
        path: line,
    }
}

pub fn road_tunnel(rng: &mut SimRng, length: f64) -> SceneParts {
    let line = road_line(length, 300.0);
    let stations = stations_along(&line, 0.5);
    let (w, h) = (6.0, 3.0);
    let mut mesh = MeshBuilder::default();
    mesh.tube(&stations, 48, |_, phi| rectangle(w, h, phi), |_, _| false);
    let mut s = 4.0;
    while s < length {
        if let Some(st) = station_at(&stations, s) {
            // Lamps on both upper corners.
            for side in [-1.0, 1.0] {
                let lamp = st.center + st.side * side * (w - 0.3) + DVec3::Z * (h - 0.3);
                mesh.oriented_box(lamp, st.tangent, st.side, DVec3::new(0.6, 0.15, 0.1));
            }
            if (s as i64) % 40 == 24 {
                // A pair of jet fans under the ceiling.
                for side in [-2.0, 2.0] {
                    let c = st.center + st.side * side + DVec3::Z * (h - 0.7);
                    mesh.primitives.push(Primitive::Cylinder {
                        a: c - st.tangent * 1.5,
                        b: c + st.tangent * 1.5,
                        radius: 0.5,
                    });
                }
            }
            if (s as i64) % 30 == 14 {
                let sign = st.center + st.side * rng.range(-2.0, 2.0) + DVec3::Z * (h - 0.8);
                mesh.oriented_box(sign, st.tangent, st.side, DVec3::new(0.05, 1.2, 0.4));
            }
            if (s as i64) % 50 == 34 {
                let niche = st.center + st.side * (w - 0.3) - DVec3::Z * 1.8;
                mesh.oriented_box(niche, st.tangent, st.side, DVec3::new(1.0, 0.3, 1.2));
            }
        }
        s += 8.0;
    }
    end_walls(&mut mesh, &line, 7.0);
    SceneParts {
        primitives: mesh.primitives,
        planes: Vec::new(),
        path: line,
    }
}

/// Closes a tunnel at both ends.
pub(super) fn end_walls(mesh: &mut MeshBuilder, line: &[DVec3], radius: f64) {
    let n = line.len();
    if n < 2 {
        return;
    }
    for (end, inward) in [
        (line[0], line[1] - line[0]),
        (line[n - 1], line[n - 2] - line[n - 1]),
    ] {
        let normal = inward.normalize();
        mesh.primitives.push(Primitive::Disk {
            center: end - normal * 0.5,
            normal,
            radius: radius * 1.5,
        });
    }
}
