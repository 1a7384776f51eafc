//! The field of view mask agrees with the simulator's LiDAR: the returns of
//! `aeos_sim`'s LiDAR, turned into the body frame at rotor angle theta, land in
//! pixels the mask marks as seen at theta; and the mask holds little that no return hits.

use aeos_sim::lidar::direction;
use aeos_types::SensorModel;
use aeos_uncertainty::grid::{
    pixel_of_direction, PixelDirections, COLUMN_WIDTH, HEIGHT, PIXEL_MARGIN, WIDTH,
};
use aeos_uncertainty::mask::SeenMask;
use aeos_uncertainty::SensorFov;

const RETURNS_PER_ANGLE: u64 = 200_000;

struct Coverage {
    /// Returns in pixels marked seen, out of all returns.
    returns_in_seen: f64,
    /// Returns outside the mask that are not next to a seen pixel.
    far_misses: usize,
    /// Seen pixels that some return hit, out of all seen pixels.
    seen_pixels_hit: f64,
}

fn coverage(model: &SensorModel, theta: f64, seen: impl Fn(usize, usize) -> bool) -> Coverage {
    let mut hit = vec![false; WIDTH * HEIGHT];
    let (mut inside, mut far_misses) = (0u64, 0usize);
    let first = (theta * 1e6) as u64; // a fresh stretch of the never-repeating pattern
    for i in first..first + RETURNS_PER_ANGLE {
        let direction_in_body = model
            .mounting
            .body_from_lidar(theta)
            .transform_vector(direction(model, i));
        let Some((u, v)) = pixel_of_direction(direction_in_body) else {
            panic!("return {i} has no direction");
        };
        hit[v * WIDTH + u] = true;
        if seen(u, v) {
            inside += 1;
        } else {
            let next_to_seen = (-1i64..=1).any(|dv| {
                (-1i64..=1).any(|du| {
                    let nv = v as i64 + dv;
                    let nu = (u as i64 + du).rem_euclid(WIDTH as i64) as usize;
                    (0..HEIGHT as i64).contains(&nv) && seen(nu, nv as usize)
                })
            });
            if !next_to_seen {
                far_misses += 1;
            }
        }
    }
    let (mut seen_count, mut seen_hit) = (0usize, 0usize);
    for v in 0..HEIGHT {
        for u in 0..WIDTH {
            if seen(u, v) {
                seen_count += 1;
                seen_hit += hit[v * WIDTH + u] as usize;
            }
        }
    }
    Coverage {
        returns_in_seen: inside as f64 / RETURNS_PER_ANGLE as f64,
        far_misses,
        seen_pixels_hit: seen_hit as f64 / seen_count as f64,
    }
}

fn pairs() -> [(SensorModel, SensorFov); 2] {
    [SensorModel::mid360_tilted(), SensorModel::narrow70()].map(|model| {
        let fov = SensorFov::of(&model);
        (model, fov)
    })
}

fn check(name: &str, theta: f64, c: &Coverage) {
    eprintln!(
        "{name} theta {:.3}: returns in seen pixels {:.4} %, far misses {}, seen pixels hit {:.2} %",
        theta,
        100.0 * c.returns_in_seen,
        c.far_misses,
        100.0 * c.seen_pixels_hit
    );
    assert!(c.returns_in_seen > 0.995, "{name} at {theta}");
    assert_eq!(c.far_misses, 0, "{name} at {theta}");
    assert!(c.seen_pixels_hit > 0.95, "{name} at {theta}");
}

#[test]
fn shifted_mask_holds_the_returns_at_whole_degrees() {
    let directions = PixelDirections::new();
    for (model, fov) in pairs() {
        let mask = SeenMask::at_zero(&fov, &directions);
        for shift in [0usize, 45, 90, 200, 333] {
            let theta = shift as f64 * COLUMN_WIDTH;
            let c = coverage(&model, theta, |u, v| mask.contains(u, v, shift));
            check(&model.name, theta, &c);
        }
    }
}

#[test]
fn per_pixel_test_holds_the_returns_at_any_angle() {
    let directions = PixelDirections::new();
    for (model, fov) in pairs() {
        for theta in [0.3, 1.234, 2.9, 4.4, 6.1] {
            let c = coverage(&model, theta, |u, v| {
                fov.sees(directions.direction_in_body(u, v), theta, PIXEL_MARGIN)
            });
            check(&model.name, theta, &c);
        }
    }
}

#[test]
fn mounting_and_ranges_match_the_simulator() {
    for (model, fov) in pairs() {
        assert_eq!(fov.min_range, model.min_range_m);
        assert_eq!(fov.max_range, model.max_range_m);
        for theta in [0.0, 0.4, 2.0, 5.9] {
            let body_from_lidar = model.mounting.body_from_lidar(theta).rotation;
            let ours = fov.lidar_from_body(theta).inverse();
            assert!(
                body_from_lidar.angle_between(ours) < 1e-12,
                "{:?}",
                model.name
            );
        }
    }
}
