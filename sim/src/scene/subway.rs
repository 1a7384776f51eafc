//! A metro line: tunnels either side of a station hall with pillars and platforms.

use glam::DVec3;

use super::mesh::{stations_along, MeshBuilder};
use super::tunnels::{end_walls, rectangle};
use super::SceneParts;
use crate::raycast::Primitive;
use crate::SimRng;

pub fn subway(rng: &mut SimRng, length: f64) -> SceneParts {
    let tunnel = (length - 120.0).max(40.0) / 2.0;
    let hall = (tunnel, tunnel + 120.0);
    let line = vec![DVec3::ZERO, DVec3::new(hall.1 + tunnel + 10.0, 0.0, 0.0)];
    let stations = stations_along(&line, 0.5);
    let in_hall = |s: f64| s > hall.0 && s < hall.1;
    let mut mesh = MeshBuilder::default();
    mesh.tube(
        &stations,
        48,
        |st, phi| {
            if in_hall(st.s) {
                // The hall: 24 m wide, floor 3.5 m below the flight line, 8 m high.
                let r = rectangle(12.0, 4.5, phi);
                let down = -phi.sin();
                if down > 0.0 && r * down > 3.5 {
                    3.5 / down
                } else {
                    r
                }
            } else {
                rectangle(2.6, 2.6, phi)
            }
        },
        |_, _| false,
    );
    // Walls closing the hall around the tunnel mouths.
    for x in [hall.0, hall.1] {
        let corner = |y: f64, z: f64| DVec3::new(x, y, z);
        mesh.quad(
            corner(-12.0, -3.5),
            corner(-2.6, -3.5),
            corner(-2.6, 4.5),
            corner(-12.0, 4.5),
        );
        mesh.quad(
            corner(2.6, -3.5),
            corner(12.0, -3.5),
            corner(12.0, 4.5),
            corner(2.6, 4.5),
        );
        mesh.quad(
            corner(-2.6, 2.6),
            corner(2.6, 2.6),
            corner(2.6, 4.5),
            corner(-2.6, 4.5),
        );
        mesh.quad(
            corner(-2.6, -3.5),
            corner(2.6, -3.5),
            corner(2.6, -2.6),
            corner(-2.6, -2.6),
        );
    }
    // Platforms along both sides, pillars in two rows on them, benches and signs.
    for side in [-1.0, 1.0] {
        let y = side * 8.5;
        mesh.axis_box(
            DVec3::new(hall.0, y - 3.5, -3.5),
            DVec3::new(hall.1, y + 3.5, -2.3),
        );
        let mut x = hall.0 + 6.0;
        while x < hall.1 - 3.0 {
            mesh.primitives.push(Primitive::Cylinder {
                a: DVec3::new(x, side * 7.0, -2.3),
                b: DVec3::new(x, side * 7.0, 4.5),
                radius: 0.45,
            });
            if rng.uniform() < 0.5 {
                let bench = DVec3::new(x + 3.0, side * 9.5, -1.9);
                mesh.axis_box(
                    bench - DVec3::new(1.0, 0.3, 0.4),
                    bench + DVec3::new(1.0, 0.3, 0.4),
                );
            }
            x += 8.0;
        }
        let mut x = hall.0 + 10.0;
        while x < hall.1 - 10.0 {
            let sign = DVec3::new(x, side * 6.0, 3.2);
            mesh.axis_box(
                sign - DVec3::new(1.5, 0.05, 0.4),
                sign + DVec3::new(1.5, 0.05, 0.4),
            );
            x += 25.0;
        }
    }
    // Rails in the tunnels and the hall.
    for y in [-0.75, 0.75] {
        mesh.axis_box(
            DVec3::new(0.0, y - 0.05, -2.6),
            DVec3::new(line[1].x, y + 0.05, -2.45),
        );
    }
    end_walls(&mut mesh, &line, 4.0);
    SceneParts {
        primitives: mesh.primitives,
        planes: Vec::new(),
        path: line,
    }
}
