//! An office floor: a ring corridor around rooms that open onto it through doors.

use glam::DVec3;

use super::mesh::MeshBuilder;
use super::SceneParts;
use crate::SimRng;

const FLOOR: f64 = 0.0;
const HEIGHT: f64 = 3.0;
const FLIGHT: f64 = 1.5;
const DOOR: (f64, f64) = (1.8, 2.3);

pub fn building(rng: &mut SimRng, length: f64) -> SceneParts {
    let (w, d) = (70.0, 50.0);
    let corridor = 3.0;
    let room_depth = 10.0;
    let mut mesh = MeshBuilder::default();
    let p = |x: f64, y: f64| DVec3::new(x, y, FLOOR);
    // Floor, ceiling and outer walls.
    mesh.quad(
        p(-1.0, -1.0),
        p(w + 1.0, -1.0),
        p(w + 1.0, d + 1.0),
        p(-1.0, d + 1.0),
    );
    let up = DVec3::Z * HEIGHT;
    mesh.quad(
        p(-1.0, -1.0) + up,
        p(w + 1.0, -1.0) + up,
        p(w + 1.0, d + 1.0) + up,
        p(-1.0, d + 1.0) + up,
    );
    for (a, b) in [
        (p(0.0, 0.0), p(w, 0.0)),
        (p(w, 0.0), p(w, d)),
        (p(w, d), p(0.0, d)),
        (p(0.0, d), p(0.0, 0.0)),
    ] {
        mesh.wall(a, b, FLOOR, HEIGHT, None);
    }
    // The inner edge of the corridor, with a door into each room; rooms behind it.
    let (x0, y0, x1, y1) = (corridor, corridor, w - corridor, d - corridor);
    let (cx0, cy0, cx1, cy1) = (
        x0 + room_depth,
        y0 + room_depth,
        x1 - room_depth,
        y1 - room_depth,
    );
    mesh.axis_box(
        DVec3::new(cx0, cy0, FLOOR),
        DVec3::new(cx1, cy1, FLOOR + HEIGHT),
    );
    let mut path = Vec::new();
    let mid = corridor / 2.0;
    let room_width = 8.0;
    // Sides in flight order (counter-clockwise): (corridor line start, end, inward normal).
    let sides = [
        (
            DVec3::new(mid, mid, FLIGHT),
            DVec3::new(w - mid, mid, FLIGHT),
            DVec3::Y,
        ),
        (
            DVec3::new(w - mid, mid, FLIGHT),
            DVec3::new(w - mid, d - mid, FLIGHT),
            -DVec3::X,
        ),
        (
            DVec3::new(w - mid, d - mid, FLIGHT),
            DVec3::new(mid, d - mid, FLIGHT),
            -DVec3::Y,
        ),
        (
            DVec3::new(mid, d - mid, FLIGHT),
            DVec3::new(mid, mid, FLIGHT),
            DVec3::X,
        ),
    ];
    for (start, end, inward) in sides {
        let along = (end - start).normalize();
        let run = (end - start).length();
        // The room band spans the inner corridor wall minus the corners' depth.
        let wall_start = start + inward * mid + along * (mid + room_depth);
        let wall_len = run - 2.0 * (mid + room_depth);
        let rooms = (wall_len / room_width).floor() as usize;
        let room_w = wall_len / rooms.max(1) as f64;
        path.push(start);
        for r in 0..rooms {
            let door_s = (r as f64 + 0.5) * room_w;
            let a = wall_start + along * (r as f64 * room_w);
            let b = a + along * room_w;
            let flat = |v: DVec3| DVec3::new(v.x, v.y, FLOOR);
            mesh.wall(
                flat(a),
                flat(b),
                FLOOR,
                HEIGHT,
                Some((room_w / 2.0, DOOR.0, DOOR.1)),
            );
            // Partition to the next room.
            mesh.wall(flat(b), flat(b + inward * room_depth), FLOOR, HEIGHT, None);
            if r == 0 {
                mesh.wall(flat(a), flat(a + inward * room_depth), FLOOR, HEIGHT, None);
            }
            // Furniture: a desk and a cabinet.
            let centre = flat(a + along * (room_w / 2.0) + inward * (room_depth / 2.0));
            let desk = centre + along * rng.range(-2.0, 2.0) + inward * 2.5;
            mesh.axis_box(
                desk - DVec3::new(0.7, 0.7, 0.0),
                desk + DVec3::new(0.7, 0.7, 0.75),
            );
            let cabinet = flat(b + inward * (room_depth - 0.5)) - along * 0.6;
            mesh.axis_box(
                cabinet - DVec3::new(0.3, 0.3, 0.0),
                cabinet + DVec3::new(0.3, 0.3, 1.9),
            );
            // Every other room: fly in through the door to its middle and back out.
            if r % 2 == 0 {
                let door_on_line = start + along * (mid + room_depth + door_s);
                path.push(door_on_line - along * 0.4);
                path.push(door_on_line + inward * (mid + room_depth / 2.0));
                path.push(door_on_line + along * 0.4);
            }
        }
    }
    path.push(sides[0].0);
    // Fly the loop again, without detours, until the paper's length is reached.
    let lap: Vec<DVec3> = sides.iter().map(|s| s.0).collect();
    while path_length(&path) < length + 10.0 {
        path.extend(lap.iter().skip(1).copied());
        path.push(sides[0].0);
    }
    SceneParts {
        primitives: mesh.primitives,
        planes: Vec::new(),
        path,
    }
}

fn path_length(path: &[DVec3]) -> f64 {
    path.windows(2).map(|w| (w[1] - w[0]).length()).sum()
}
