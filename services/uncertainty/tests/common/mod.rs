//! Synthetic panoramas: ray-cast pixel centres against a few bounded planes and cylinders.

#![allow(dead_code)]

use aeos_types::Panorama;
use aeos_uncertainty::grid::{PixelDirections, HEIGHT, WIDTH};
use glam::DVec3;

/// A surface the pixel rays can hit.
#[derive(Debug, Clone, Copy)]
pub enum Surface {
    /// The plane `normal . x = offset`, hit only inside the box `[min, max]`.
    Plane {
        normal: DVec3,
        offset: f64,
        min: DVec3,
        max: DVec3,
    },
    /// A cylinder of `radius` about the x axis, for `x` in `[x_min, x_max]`.
    TunnelAlongX { radius: f64, x_min: f64, x_max: f64 },
}

impl Surface {
    /// Distance along the unit ray from the body origin, and the unit normal there.
    fn hit(&self, direction: DVec3) -> Option<(f64, DVec3)> {
        const SLACK: f64 = 1e-9;
        match *self {
            Surface::Plane {
                normal,
                offset,
                min,
                max,
            } => {
                let along = normal.dot(direction);
                if along.abs() < 1e-12 {
                    return None;
                }
                let t = offset / along;
                let p = direction * t;
                let inside = p.cmpge(min - SLACK).all() && p.cmple(max + SLACK).all();
                (t > 0.0 && inside).then_some((t, normal))
            }
            Surface::TunnelAlongX {
                radius,
                x_min,
                x_max,
            } => {
                let across = direction.y.hypot(direction.z);
                if across < 1e-12 {
                    return None;
                }
                let t = radius / across;
                let p = direction * t;
                (p.x >= x_min && p.x <= x_max).then(|| (t, DVec3::new(0.0, p.y, p.z).normalize()))
            }
        }
    }
}

/// A zeroed panorama on the heap (it is about 1 MB), the body at the origin unrotated.
pub fn empty_panorama() -> Box<Panorama> {
    let mut panorama = bytemuck::zeroed_box::<Panorama>();
    panorama.body_orientation = [0.0, 0.0, 0.0, 1.0];
    panorama
}

/// Each pixel centre's nearest hit among `surfaces`: range and normal, 0 where none.
pub fn render(surfaces: &[Surface]) -> Box<Panorama> {
    let directions = PixelDirections::new();
    let mut panorama = empty_panorama();
    for v in 0..HEIGHT {
        for u in 0..WIDTH {
            let direction = directions.direction_in_body(u, v);
            let nearest = surfaces
                .iter()
                .filter_map(|s| s.hit(direction))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((range, normal)) = nearest {
                panorama.depth_hi[v * WIDTH + u] = range as f32;
                panorama.normal_hi[v * WIDTH + u] = normal.as_vec3().to_array();
            }
        }
    }
    panorama
}

fn plane(normal: DVec3, offset: f64, min: DVec3, max: DVec3) -> Surface {
    Surface::Plane {
        normal,
        offset,
        min,
        max,
    }
}

/// On the +x side a corner (floor at z = -1.5 and walls at x = 3 and y = 3, meeting at
/// azimuth 45 deg); on the -x side only the wall x = -3 (azimuths 135 to 225 deg).
pub fn corner_and_single_wall() -> Vec<Surface> {
    vec![
        plane(
            DVec3::Z,
            -1.5,
            DVec3::new(0.0, -3.0, -1.5),
            DVec3::new(3.0, 3.0, -1.5),
        ),
        plane(
            DVec3::X,
            3.0,
            DVec3::new(3.0, -3.0, -1.5),
            DVec3::new(3.0, 3.0, 1.5),
        ),
        plane(
            DVec3::Y,
            3.0,
            DVec3::new(0.0, 3.0, -1.5),
            DVec3::new(3.0, 3.0, 1.5),
        ),
        plane(
            DVec3::X,
            -3.0,
            DVec3::new(-3.0, -3.0, -1.5),
            DVec3::new(-3.0, 3.0, 1.5),
        ),
    ]
}

/// A 3 m radius tunnel along x, closed by walls 25 m ahead and behind: every pixel hit.
pub fn tunnel() -> Vec<Surface> {
    let far = DVec3::new(25.0, 3.0, 3.0);
    vec![
        Surface::TunnelAlongX {
            radius: 3.0,
            x_min: -25.0,
            x_max: 25.0,
        },
        plane(DVec3::X, 25.0, far * DVec3::new(1.0, -1.0, -1.0), far),
        plane(DVec3::X, -25.0, -far, far * DVec3::new(-1.0, 1.0, 1.0)),
    ]
}

/// A room 10 x 6 x 4 m, off centre, with a box and a pillar: structure that changes with
/// the rotor angle for both sensors, including ranges beyond 40 m through an open door.
pub fn cluttered_room() -> Vec<Surface> {
    vec![
        plane(
            DVec3::Z,
            -1.2,
            DVec3::new(-4.0, -2.5, -1.2),
            DVec3::new(6.0, 3.5, -1.2),
        ),
        plane(
            DVec3::Z,
            2.8,
            DVec3::new(-4.0, -2.5, 2.8),
            DVec3::new(6.0, 3.5, 2.8),
        ),
        plane(
            DVec3::X,
            6.0,
            DVec3::new(6.0, -2.5, -1.2),
            DVec3::new(6.0, 3.5, 2.8),
        ),
        plane(
            DVec3::X,
            -4.0,
            DVec3::new(-4.0, -2.5, -1.2),
            DVec3::new(-4.0, 3.5, 2.8),
        ),
        plane(
            DVec3::Y,
            3.5,
            DVec3::new(-4.0, 3.5, -1.2),
            DVec3::new(6.0, 3.5, 2.8),
        ),
        // The -y wall has a door from x = 0 to 1.5 onto a long corridor wall at y = -45.
        plane(
            DVec3::Y,
            -2.5,
            DVec3::new(-4.0, -2.5, -1.2),
            DVec3::new(0.0, -2.5, 2.8),
        ),
        plane(
            DVec3::Y,
            -2.5,
            DVec3::new(1.5, -2.5, -1.2),
            DVec3::new(6.0, -2.5, 2.8),
        ),
        plane(
            DVec3::Y,
            -45.0,
            DVec3::new(-100.0, -45.0, -50.0),
            DVec3::new(100.0, -45.0, 50.0),
        ),
        // A tilted panel and a box face.
        plane(
            DVec3::new(1.0, 1.0, 0.5).normalize(),
            3.0,
            DVec3::new(0.0, 0.0, -1.2),
            DVec3::new(4.0, 4.0, 2.8),
        ),
        plane(
            DVec3::Y,
            1.0,
            DVec3::new(-3.0, 1.0, -1.2),
            DVec3::new(-1.5, 1.0, 0.0),
        ),
    ]
}
