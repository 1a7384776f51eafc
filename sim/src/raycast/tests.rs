//! Tests of the ray caster: closed-form ranges, normals, occlusion, BVH against brute force,
//! range limits, bad input and free segments.

// `x % n == 0` rather than `is_multiple_of` (Rust 1.87), for the workspace MSRV of 1.85.
#![allow(clippy::manual_is_multiple_of)]

use super::primitive::{plane, Prepared};
use super::*;
use crate::SimRng;
use glam::{DQuat, DVec3};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Relative tolerance of ranges against closed forms (f64 throughout; the largest errors
/// measured are 3e-14 (triangles) to 6e-12 (a cylinder seen from 1 cm, 2.8 km from the
/// origin), i.e. about 1e-13 m absolute).
const REL: f64 = 1e-9;

fn assert_range(hit: Option<Hit>, expected: f64, what: &str) -> Hit {
    let hit = hit.unwrap_or_else(|| panic!("{what}: no hit, expected range {expected}"));
    let rel = (hit.range - expected).abs() / expected.abs();
    assert!(
        rel <= REL,
        "{what}: range {} expected {expected} (relative error {rel:e})",
        hit.range
    );
    hit
}

/// The hit's normal is unit and faces the ray origin, and its point is origin + range*dir.
fn assert_normal(hit: &Hit, origin: DVec3, dir: DVec3) {
    assert!(
        (hit.normal.length() - 1.0).abs() < 1e-12,
        "normal {} is not unit",
        hit.normal
    );
    assert!(
        hit.normal.dot(dir) <= 0.0,
        "normal {} faces away from the origin (dir {dir})",
        hit.normal
    );
    assert!(
        (hit.point - (origin + dir * hit.range)).length() <= 1e-12 * hit.point.length().max(1.0)
    );
}

fn unit_random(rng: &mut SimRng) -> DVec3 {
    let z = rng.range(-1.0, 1.0);
    let phi = rng.range(0.0, TAU);
    let s = (1.0 - z * z).sqrt();
    DVec3::new(s * phi.cos(), s * phi.sin(), z)
}

/// A rigid motion applied to scenes and rays: ranges are invariant under it.
fn motions() -> Vec<(DQuat, DVec3)> {
    vec![
        (DQuat::IDENTITY, DVec3::ZERO),
        (DQuat::IDENTITY, DVec3::new(2000.0, -1500.0, 300.0)),
        (
            DQuat::from_axis_angle(DVec3::new(0.3, -0.8, 0.5).normalize(), 1.1),
            DVec3::new(-1800.0, 900.0, -2000.0),
        ),
    ]
}

#[test]
fn plane_range_is_distance_over_cosine() {
    let mut rng = SimRng::new(1);
    for (q, shift) in motions() {
        let n = q * DVec3::Z;
        let g = Geometry::with_planes(vec![], vec![(shift, n * 3.0)]).unwrap();
        for _ in 0..200 {
            let h = rng.range(0.2, 50.0);
            let origin =
                shift + q * DVec3::new(rng.range(-500.0, 500.0), rng.range(-500.0, 500.0), h);
            let angle = rng.range(0.0, 1.5);
            let az = rng.range(0.0, TAU);
            let dir = q * DVec3::new(angle.sin() * az.cos(), angle.sin() * az.sin(), -angle.cos());
            let hit = assert_range(g.cast(origin, dir, 0.0, 1e6), h / angle.cos(), "plane");
            assert_normal(&hit, origin, dir);
            assert!((hit.normal - n).length() < 1e-12);
            assert_eq!(g.hit_plane(&hit), Some(0));
            assert_eq!(hit.primitive, 0);
            // Going away from the plane: nothing.
            assert!(g.cast(origin, -dir, 0.0, 1e6).is_none());
        }
    }
}

/// A 1 km square of two triangles at distance 10 (the square x = 10 in its own frame).
fn triangle_wall(q: DQuat, shift: DVec3) -> Vec<Primitive> {
    let p = |y: f64, z: f64| shift + q * DVec3::new(10.0, y, z);
    vec![
        Primitive::Triangle {
            a: p(-500.0, -500.0),
            b: p(500.0, -500.0),
            c: p(500.0, 500.0),
        },
        Primitive::Triangle {
            a: p(-500.0, -500.0),
            b: p(500.0, 500.0),
            c: p(-500.0, 500.0),
        },
    ]
}

#[test]
fn triangle_pair_range_is_distance_over_cosine_and_the_diagonal_has_no_crack() {
    let mut rng = SimRng::new(2);
    for (q, shift) in motions() {
        let g = Geometry::build(triangle_wall(q, shift)).unwrap();
        for i in 0..400 {
            let (y, z) = (rng.range(-20.0, 20.0), rng.range(-20.0, 20.0));
            // Half of the rays aim exactly at the shared diagonal y = z.
            let target_y = rng.range(-400.0, 400.0);
            let target_z = if i % 2 == 0 {
                target_y
            } else {
                rng.range(-400.0, 400.0)
            };
            let origin_local = DVec3::new(0.0, y, z);
            let dir_local = (DVec3::new(10.0, target_y, target_z) - origin_local).normalize();
            let (origin, dir) = (shift + q * origin_local, q * dir_local);
            let hit = assert_range(
                g.cast(origin, dir, 0.0, 1e4),
                10.0 / dir_local.x,
                "triangle pair",
            );
            assert_normal(&hit, origin, dir);
            // Both sides hit.
            let back = shift + q * DVec3::new(20.0, y, z);
            let back_dir = q * DVec3::new(-dir_local.x, dir_local.y, dir_local.z);
            assert_range(
                g.cast(back, back_dir, 0.0, 1e4),
                10.0 / dir_local.x,
                "triangle back side",
            );
        }
        // Outside the square: nothing.
        let origin = shift + q * DVec3::new(0.0, 600.0, 0.0);
        assert!(g.cast(origin, q * DVec3::X, 0.0, 1e4).is_none());
    }
}

#[test]
fn sphere_ranges_from_outside_and_inside() {
    let mut rng = SimRng::new(3);
    for (_, shift) in motions() {
        let center = shift + DVec3::new(3.0, -4.0, 1.0);
        let r = 2.5;
        let g = Geometry::build(vec![Primitive::Sphere { center, radius: r }]).unwrap();
        for _ in 0..300 {
            // Outside, at distance D, aimed off-centre by theta (impact parameter D sin theta).
            let u = unit_random(&mut rng);
            let dist = rng.range(r * 1.01, 100.0);
            let origin = center + u * dist;
            let max_theta = (r / dist).asin();
            let theta = rng.range(0.0, max_theta * 0.999);
            let (side, _) = u.any_orthonormal_pair();
            let dir = (DQuat::from_axis_angle(side, theta) * -u).normalize();
            let expected = dist * theta.cos() - (r * r - (dist * theta.sin()).powi(2)).sqrt();
            let hit = assert_range(g.cast(origin, dir, 0.0, 1e3), expected, "sphere outside");
            assert_normal(&hit, origin, dir);
            assert!(((hit.point - center).length() - r).abs() < 1e-12 * dist.max(1.0) * 10.0);
            // Missing it.
            let miss = DQuat::from_axis_angle(side, max_theta * 1.001 + 1e-6) * -u;
            assert!(g.cast(origin, miss, 0.0, 1e3).is_none());

            // Inside: origin at offset f from the centre.
            let f = unit_random(&mut rng) * rng.range(0.0, r * 0.99);
            let origin = center + f;
            let dir = unit_random(&mut rng);
            let b = f.dot(dir);
            let expected = -b + (b * b - f.length_squared() + r * r).sqrt();
            let hit = assert_range(g.cast(origin, dir, 0.0, 1e3), expected, "sphere inside");
            assert_normal(&hit, origin, dir);
            assert!(
                hit.normal.dot(hit.point - center) < 0.0,
                "inside: normal points inwards"
            );
        }
    }
}

#[test]
fn cylinder_ranges_inside_a_tunnel_and_from_outside() {
    let mut rng = SimRng::new(4);
    for (q, shift) in motions() {
        // A 2 km tunnel of radius 5 along the local x axis.
        let r = 5.0;
        let a = shift + q * DVec3::new(-1000.0, 0.0, 0.0);
        let b = shift + q * DVec3::new(1000.0, 0.0, 0.0);
        let g = Geometry::build(vec![Primitive::Cylinder { a, b, radius: r }]).unwrap();
        for _ in 0..300 {
            // Inside, on the axis: range = r / sin(angle to the axis).
            let x = rng.range(-900.0, 900.0);
            let alpha = rng.range(0.05, PI - 0.05);
            let az = rng.range(0.0, TAU);
            let dir_local = DVec3::new(alpha.cos(), alpha.sin() * az.cos(), alpha.sin() * az.sin());
            let (origin, dir) = (shift + q * DVec3::new(x, 0.0, 0.0), q * dir_local);
            let hit = assert_range(
                g.cast(origin, dir, 0.0, 1e4),
                r / alpha.sin(),
                "tunnel inside",
            );
            assert_normal(&hit, origin, dir);

            // Outside, at distance D from the axis, the ray in a plane through the axis.
            let dist = rng.range(r + 0.01, 200.0);
            let beta = rng.range(-1.2, 1.2);
            let az = rng.range(0.0, TAU);
            let radial = DVec3::new(0.0, az.cos(), az.sin());
            let origin_local = DVec3::new(x * 0.5, 0.0, 0.0) + radial * dist;
            let dir_local = DVec3::X * beta.sin() - radial * beta.cos();
            let (origin, dir) = (shift + q * origin_local, q * dir_local);
            let hit = assert_range(
                g.cast(origin, dir, 0.0, 1e4),
                (dist - r) / beta.cos(),
                "cylinder outside",
            );
            assert_normal(&hit, origin, dir);
            assert!(
                hit.normal.dot(q * radial) > 0.99,
                "outside: normal points outwards"
            );
        }
        // Open ends: a ray along the axis leaves through the end.
        let origin = shift + q * DVec3::new(0.0, 1.0, 0.0);
        assert!(g.cast(origin, q * DVec3::X, 0.0, 1e5).is_none());
        // Past the end of a finite cylinder: the ray passes beside it.
        let origin = shift + q * DVec3::new(1000.5, 20.0, 0.0);
        assert!(g.cast(origin, q * -DVec3::Y, 0.0, 1e5).is_none());
    }
}

#[test]
fn disk_range_and_radius() {
    let mut rng = SimRng::new(5);
    for (q, shift) in motions() {
        let normal = q * DVec3::new(0.0, 0.0, 2.0); // not unit on purpose
        let center = shift + q * DVec3::new(1.0, 2.0, 3.0);
        let r = 0.15;
        let g = Geometry::build(vec![Primitive::Disk {
            center,
            normal,
            radius: r,
        }])
        .unwrap();
        for _ in 0..300 {
            let h = rng.range(0.5, 30.0) * if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
            let rho = rng.range(0.0, 2.0 * r);
            let phi = rng.range(0.0, TAU);
            let target_local = DVec3::new(1.0 + rho * phi.cos(), 2.0 + rho * phi.sin(), 3.0);
            let origin_local = DVec3::new(rng.range(-5.0, 5.0), rng.range(-5.0, 5.0), 3.0 + h);
            let dir_local = (target_local - origin_local).normalize();
            let (origin, dir) = (shift + q * origin_local, q * dir_local);
            let hit = g.cast(origin, dir, 0.0, 1e3);
            if rho < r * 0.999 {
                let hit = assert_range(hit, h.abs() / dir_local.z.abs(), "disk");
                assert_normal(&hit, origin, dir);
            } else if rho > r * 1.001 {
                assert!(hit.is_none(), "outside the disk radius");
            }
        }
    }
}

#[test]
fn occlusion_a_sphere_hides_the_wall_and_a_grazing_ray_reaches_it() {
    let mut prims = triangle_wall(DQuat::IDENTITY, DVec3::ZERO);
    prims.push(Primitive::Sphere {
        center: DVec3::new(5.0, 0.0, 0.0),
        radius: 0.5,
    });
    let g = Geometry::build(prims).unwrap();
    let origin = DVec3::ZERO;
    let hit = assert_range(g.cast(origin, DVec3::X, 0.0, 100.0), 4.5, "sphere in front");
    assert_eq!(hit.primitive, 2);
    // Just past the sphere's silhouette: the wall.
    for y in [0.5001, 0.51, -0.5001] {
        let o = DVec3::new(0.0, y, 0.0);
        let hit = assert_range(g.cast(o, DVec3::X, 0.0, 100.0), 10.0, "grazing");
        assert!(hit.primitive < 2);
    }
    // Just inside the silhouette: still the sphere.
    let o = DVec3::new(0.0, 0.4999, 0.0);
    assert_eq!(g.cast(o, DVec3::X, 0.0, 100.0).unwrap().primitive, 2);
    // From beyond the wall looking back: the wall hides the sphere.
    let hit = g
        .cast(DVec3::new(20.0, 0.0, 0.0), -DVec3::X, 0.0, 100.0)
        .unwrap();
    assert!(hit.primitive < 2 && (hit.range - 10.0).abs() < 1e-12);
    // And with min_range past the wall, the sphere's far side.
    let hit = g
        .cast(DVec3::new(20.0, 0.0, 0.0), -DVec3::X, 10.5, 100.0)
        .unwrap();
    assert_eq!(hit.primitive, 2);
    assert!((hit.range - 14.5).abs() < 1e-12);
}

#[test]
fn a_plane_occludes_primitives_behind_it_and_primitives_in_front_occlude_it() {
    let g = Geometry::with_planes(
        vec![
            Primitive::Sphere {
                center: DVec3::new(0.0, 0.0, -5.0),
                radius: 1.0,
            },
            Primitive::Sphere {
                center: DVec3::new(0.0, 0.0, 3.0),
                radius: 1.0,
            },
        ],
        vec![(DVec3::ZERO, DVec3::Z)],
    )
    .unwrap();
    let down = -DVec3::Z;
    let hit = g
        .cast(DVec3::new(0.0, 0.0, 10.0), down, 0.0, 100.0)
        .unwrap();
    assert_eq!((hit.primitive, hit.range), (1, 6.0));
    let hit = g
        .cast(DVec3::new(0.0, 0.0, 10.0), down, 8.0, 100.0)
        .unwrap();
    assert_eq!(g.hit_plane(&hit), Some(0));
    assert_eq!((hit.primitive, hit.range), (2, 10.0));
    assert_eq!(hit.normal, DVec3::Z);
}

/// A random scene of `n` primitives of every kind in a 20 m cube around `shift`.
fn random_scene(rng: &mut SimRng, n: usize, shift: DVec3) -> Vec<Primitive> {
    let point = |rng: &mut SimRng| {
        shift
            + DVec3::new(
                rng.range(-10.0, 10.0),
                rng.range(-10.0, 10.0),
                rng.range(-10.0, 10.0),
            )
    };
    (0..n)
        .map(|i| match i % 4 {
            0 => {
                let a = point(rng);
                let s = rng.range(0.1, 5.0);
                Primitive::Triangle {
                    a,
                    b: a + unit_random(rng) * s,
                    c: a + unit_random(rng) * s,
                }
            }
            1 => Primitive::Sphere {
                center: point(rng),
                radius: rng.range(0.05, 2.0),
            },
            2 => {
                let a = point(rng);
                Primitive::Cylinder {
                    a,
                    b: a + unit_random(rng) * rng.range(0.1, 8.0),
                    radius: rng.range(0.05, 1.5),
                }
            }
            _ => Primitive::Disk {
                center: point(rng),
                normal: unit_random(rng) * rng.range(0.5, 2.0),
                radius: rng.range(0.05, 2.0),
            },
        })
        .collect()
}

/// Nearest hit over every primitive and plane, the definition that the BVH must match.
fn brute_force(
    prims: &[Primitive],
    planes: &[(DVec3, DVec3)],
    o: DVec3,
    d: DVec3,
    tmin: f64,
    tmax: f64,
) -> Option<(f64, usize)> {
    let mut best: Option<(f64, usize)> = None;
    let plane_hits = planes
        .iter()
        .map(|&(p0, n)| plane(o, d, p0, n.normalize(), tmin));
    let prim_hits = prims.iter().map(|p| Prepared::new(p).intersect(o, d, tmin));
    for (i, t) in prim_hits.chain(plane_hits).enumerate() {
        if t.is_finite() && t <= tmax && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, i));
        }
    }
    best
}

fn random_ray(rng: &mut SimRng, shift: DVec3, k: usize) -> (DVec3, DVec3) {
    let mut dir = unit_random(rng);
    match k % 8 {
        // Axis-aligned and axis-plane directions (zero components).
        0 => dir = [DVec3::X, -DVec3::Y, DVec3::Z, -DVec3::X][(k / 8) % 4],
        1 => dir = DVec3::new(dir.x, 0.0, dir.z).normalize(),
        _ => {}
    }
    let origin = if k % 5 == 0 {
        // From far outside, aimed into the scene.
        let far = shift + unit_random(rng) * rng.range(100.0, 20_000.0);
        let target = shift
            + DVec3::new(
                rng.range(-10.0, 10.0),
                rng.range(-10.0, 10.0),
                rng.range(-10.0, 10.0),
            );
        dir = (target - far).normalize();
        far
    } else {
        shift
            + DVec3::new(
                rng.range(-15.0, 15.0),
                rng.range(-15.0, 15.0),
                rng.range(-15.0, 15.0),
            )
    };
    (origin, dir)
}

fn check_against_brute_force(seed: u64, n: usize, with_planes: bool) {
    let mut rng = SimRng::new(seed);
    let shift = if seed % 2 == 0 {
        DVec3::ZERO
    } else {
        DVec3::new(
            rng.range(-5000.0, 5000.0),
            rng.range(-5000.0, 5000.0),
            rng.range(-500.0, 500.0),
        )
    };
    let prims = random_scene(&mut rng, n, shift);
    let planes = if with_planes {
        vec![(
            shift + DVec3::new(0.0, 0.0, -9.0),
            DVec3::new(0.1, 0.0, 1.0),
        )]
    } else {
        vec![]
    };
    let g = Geometry::with_planes(prims.clone(), planes.clone()).unwrap();
    let mut portable = Geometry::with_planes(prims.clone(), planes.clone()).unwrap();
    portable.force_portable();
    let mut hits = 0;
    for k in 0..1000 {
        let (o, d) = random_ray(&mut rng, shift, k);
        let (tmin, tmax) = match k % 3 {
            0 => (0.0, f64::INFINITY),
            1 => (rng.range(0.0, 2.0), rng.range(2.0, 40.0)),
            _ => (0.1, 100.0),
        };
        let tmax = if k % 5 == 0 { f64::INFINITY } else { tmax };
        let got = g.cast(o, d, tmin, tmax);
        assert_eq!(
            got,
            portable.cast(o, d, tmin, tmax),
            "seed {seed} ray {k}: slab tests differ"
        );
        let want = brute_force(&prims, &planes, o, d, tmin, tmax);
        match (got, want) {
            (None, None) => {}
            (Some(h), Some((t, i))) => {
                hits += 1;
                assert_eq!(
                    h.range, t,
                    "seed {seed} ray {k}: range differs from brute force"
                );
                if h.primitive as usize != i {
                    // Only a tie may pick another primitive.
                    let other = brute_force(
                        &prims[h.primitive as usize..=h.primitive as usize],
                        &[],
                        o,
                        d,
                        tmin,
                        tmax,
                    );
                    assert!(
                        h.primitive as usize >= prims.len() || other.map(|x| x.0) == Some(t),
                        "seed {seed} ray {k}: primitive {} instead of {i}",
                        h.primitive
                    );
                }
                assert_normal(&h, o, d);
            }
            (got, want) => panic!(
                "seed {seed} ray {k} ({o}, {d}, {tmin}, {tmax}): BVH {got:?}, brute force {want:?}"
            ),
        }
        // segment_is_free agrees with casting.
        if k % 4 == 0 {
            let len = rng.range(0.5, 30.0);
            let b = o + d * len;
            let free = brute_force(&prims, &planes, o, d, 0.0, len).is_none();
            assert_eq!(
                g.segment_is_free(o, b),
                free,
                "seed {seed} ray {k}: segment"
            );
        }
    }
    assert!(
        hits > 100,
        "seed {seed}: too few hits ({hits}) to be a test"
    );
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 48,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]
    #[test]
    fn bvh_equals_brute_force_nearest(seed in any::<u64>(), n in 150usize..260, planes in any::<bool>()) {
        check_against_brute_force(seed, n, planes);
    }
}

/// Clusters of small primitives kilometres apart under one 8 km ground (so the BVH's f32
/// frame spans kilometres while the primitives are centimetres to metres): still exact.
#[test]
fn bvh_equals_brute_force_in_a_kilometre_scene() {
    let mut rng = SimRng::new(11);
    let centers: Vec<DVec3> = (0..8)
        .map(|_| {
            DVec3::new(
                rng.range(-3000.0, 3000.0),
                rng.range(-3000.0, 3000.0),
                rng.range(0.0, 50.0),
            )
        })
        .collect();
    let mut prims: Vec<Primitive> = centers
        .iter()
        .flat_map(|&c| random_scene(&mut rng, 100, c))
        .collect();
    prims.extend(
        triangle_wall(
            DQuat::from_axis_angle(DVec3::Y, FRAC_PI_2),
            DVec3::new(0.0, 0.0, -20.0),
        )
        .iter()
        .map(|t| match *t {
            // The 1 km wall scaled to an 8 km ground.
            Primitive::Triangle { a, b, c } => {
                let s = |p: DVec3| DVec3::new(p.x * 8.0, p.y * 8.0, p.z);
                Primitive::Triangle {
                    a: s(a),
                    b: s(b),
                    c: s(c),
                }
            }
            other => other,
        }),
    );
    let g = Geometry::build(prims.clone()).unwrap();
    let mut hits = 0;
    for k in 0..4000 {
        let (o, d) = random_ray(&mut rng, centers[k % centers.len()], k);
        let got = g.cast(o, d, 0.0, f64::INFINITY);
        let want = brute_force(&prims, &[], o, d, 0.0, f64::INFINITY);
        assert_eq!(got.map(|h| h.range), want.map(|w| w.0), "ray {k}");
        hits += usize::from(got.is_some());
    }
    assert!(hits > 2000, "{hits}");
}

#[test]
fn bvh_equals_brute_force_for_tiny_scenes() {
    for n in 1..12 {
        let mut rng = SimRng::new(100 + n as u64);
        let prims = random_scene(&mut rng, n, DVec3::ZERO);
        let g = Geometry::build(prims.clone()).unwrap();
        for k in 0..400 {
            let (o, d) = random_ray(&mut rng, DVec3::ZERO, k);
            let got = g.cast(o, d, 0.0, f64::INFINITY).map(|h| h.range);
            let want = brute_force(&prims, &[], o, d, 0.0, f64::INFINITY).map(|x| x.0);
            assert_eq!(got, want, "n {n} ray {k}");
        }
    }
}

/// A closed triangle tube (a tunnel mesh) seen from inside: every ray hits a wall, also
/// rays aimed exactly at vertices and edges, and the hit agrees with brute force.
#[test]
fn a_closed_tunnel_mesh_never_leaks() {
    let (around, rings, spacing, r) = (32usize, 400usize, 0.25, 5.0);
    let shift = DVec3::new(1900.0, -700.0, 40.0);
    let vertex = |i: usize, k: usize| {
        let phi = TAU * (k % around) as f64 / around as f64;
        shift + DVec3::new(i as f64 * spacing, r * phi.cos(), r * phi.sin())
    };
    let mut prims = Vec::new();
    for i in 0..rings {
        for k in 0..around {
            let (a, b, c, d) = (
                vertex(i, k),
                vertex(i + 1, k),
                vertex(i + 1, k + 1),
                vertex(i, k + 1),
            );
            prims.push(Primitive::Triangle { a, b, c });
            prims.push(Primitive::Triangle { a, b: c, c: d });
        }
    }
    let g = Geometry::build(prims.clone()).unwrap();
    let mut rng = SimRng::new(6);
    let length = rings as f64 * spacing;
    for k in 0..3000 {
        let origin = shift
            + DVec3::new(
                rng.range(0.3, 0.7) * length,
                rng.range(-2.0, 2.0),
                rng.range(-2.0, 2.0),
            );
        let target = match k % 3 {
            0 => vertex(
                rng.range(0.0, rings as f64) as usize,
                rng.range(0.0, around as f64) as usize,
            ),
            1 => {
                let i = rng.range(0.0, rings as f64) as usize;
                let kk = rng.range(0.0, around as f64) as usize;
                vertex(i, kk).lerp(vertex(i + 1, kk + 1), rng.uniform())
            }
            _ => {
                let i = rng.range(0.0, rings as f64) as usize;
                let kk = rng.range(0.0, around as f64) as usize;
                vertex(i, kk).lerp(vertex(i, kk + 1), rng.uniform())
            }
        };
        let dir = (target - origin).normalize();
        let hit = g.cast(origin, dir, 0.0, 1e4);
        let want = brute_force(&prims, &[], origin, dir, 0.0, 1e4);
        let hit = hit.unwrap_or_else(|| panic!("ray {k} leaked through the tunnel wall"));
        assert_eq!(Some(hit.range), want.map(|w| w.0), "ray {k}");
        let expected = (target - origin).length();
        assert!(
            (hit.range - expected).abs() <= 1e-9 * expected,
            "ray {k}: range {} expected {expected}",
            hit.range
        );
        assert_normal(&hit, origin, dir);
    }
}

#[test]
fn min_and_max_range_are_respected() {
    let g = Geometry::with_planes(
        vec![Primitive::Sphere {
            center: DVec3::ZERO,
            radius: 1.0,
        }],
        vec![(DVec3::new(0.0, 0.0, -10.0), DVec3::Z)],
    )
    .unwrap();
    let o = DVec3::new(0.0, 0.0, 5.0);
    let down = -DVec3::Z;
    let range = |min: f64, max: f64| g.cast(o, down, min, max).map(|h| h.range);
    assert_eq!(range(0.0, 100.0), Some(4.0));
    assert_eq!(range(0.0, 4.0), Some(4.0), "max_range is inclusive");
    assert_eq!(range(0.0, 3.999), None);
    assert_eq!(range(3.999, 100.0), Some(4.0));
    assert_eq!(range(4.0, 100.0), Some(6.0), "min_range is exclusive");
    assert_eq!(range(5.0, 100.0), Some(6.0));
    assert_eq!(range(6.0, 100.0), Some(15.0), "past the sphere: the plane");
    assert_eq!(range(6.0, 14.9), None);
    assert_eq!(range(15.0, 100.0), None);
    assert_eq!(range(10.0, 5.0), None, "empty interval");
    assert_eq!(g.cast(DVec3::NAN, down, 0.0, 100.0), None);
}

#[test]
fn bad_input_is_rejected_with_its_index() {
    let good = Primitive::Sphere {
        center: DVec3::ZERO,
        radius: 1.0,
    };
    let check = |bad: Primitive| {
        let err = Geometry::build(vec![good, good, bad, good]).unwrap_err();
        match err {
            GeometryError::NonFinite { index } | GeometryError::Degenerate { index, .. } => {
                assert_eq!(index, 2, "{err}")
            }
            other => panic!("unexpected {other}"),
        }
        err
    };
    let nan = check(Primitive::Triangle {
        a: DVec3::ZERO,
        b: DVec3::new(f64::NAN, 0.0, 0.0),
        c: DVec3::Y,
    });
    assert!(matches!(nan, GeometryError::NonFinite { .. }));
    assert!(matches!(
        check(Primitive::Sphere {
            center: DVec3::ZERO,
            radius: f64::INFINITY
        }),
        GeometryError::NonFinite { .. }
    ));
    let degenerate = [
        Primitive::Triangle {
            a: DVec3::ZERO,
            b: DVec3::X,
            c: DVec3::X * 2.0,
        },
        Primitive::Triangle {
            a: DVec3::ONE,
            b: DVec3::ONE,
            c: DVec3::Y,
        },
        Primitive::Sphere {
            center: DVec3::ZERO,
            radius: 0.0,
        },
        Primitive::Sphere {
            center: DVec3::ZERO,
            radius: -1.0,
        },
        Primitive::Cylinder {
            a: DVec3::ONE,
            b: DVec3::ONE,
            radius: 1.0,
        },
        Primitive::Cylinder {
            a: DVec3::ZERO,
            b: DVec3::ONE,
            radius: 0.0,
        },
        Primitive::Disk {
            center: DVec3::ZERO,
            normal: DVec3::ZERO,
            radius: 1.0,
        },
        Primitive::Disk {
            center: DVec3::ZERO,
            normal: DVec3::Z,
            radius: -0.1,
        },
        Primitive::Sphere {
            center: DVec3::splat(1e13),
            radius: 1.0,
        },
    ];
    for bad in degenerate {
        let err = check(bad);
        assert!(
            matches!(err, GeometryError::Degenerate { .. }),
            "{bad:?}: {err}"
        );
    }
    assert!(matches!(Geometry::build(vec![]), Err(GeometryError::Empty)));
    assert!(matches!(
        Geometry::with_planes(
            vec![good],
            vec![(DVec3::ZERO, DVec3::Z), (DVec3::ZERO, DVec3::ZERO)]
        ),
        Err(GeometryError::DegeneratePlane { index: 1, .. })
    ));
    assert!(matches!(
        Geometry::with_planes(vec![], vec![(DVec3::new(0.0, f64::NAN, 0.0), DVec3::Z)]),
        Err(GeometryError::NonFinitePlane { index: 0 })
    ));
}

#[test]
fn segment_is_free_true_and_false() {
    let mut prims = triangle_wall(DQuat::IDENTITY, DVec3::ZERO);
    prims.push(Primitive::Sphere {
        center: DVec3::new(5.0, 0.0, 0.0),
        radius: 0.5,
    });
    prims.push(Primitive::Cylinder {
        a: DVec3::new(-100.0, 0.0, 0.0),
        b: DVec3::new(0.0, 0.0, 0.0),
        radius: 3.0,
    });
    let g = Geometry::with_planes(prims, vec![(DVec3::new(0.0, 0.0, -20.0), DVec3::Z)]).unwrap();
    let p = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
    assert!(
        g.segment_is_free(p(6.0, 0.0, 0.0), p(9.0, 0.0, 0.0)),
        "between sphere and wall"
    );
    assert!(
        !g.segment_is_free(p(6.0, 0.0, 0.0), p(11.0, 0.0, 0.0)),
        "through the wall"
    );
    assert!(
        !g.segment_is_free(p(11.0, 0.0, 0.0), p(6.0, 0.0, 0.0)),
        "through the wall, back"
    );
    assert!(
        !g.segment_is_free(p(3.0, 0.0, 0.0), p(7.0, 0.0, 0.0)),
        "through the sphere"
    );
    assert!(
        g.segment_is_free(p(3.0, 0.6, 0.0), p(7.0, 0.6, 0.0)),
        "beside the sphere"
    );
    assert!(
        g.segment_is_free(p(-90.0, 0.0, 0.0), p(-10.0, 1.0, 1.0)),
        "inside the tube"
    );
    assert!(
        !g.segment_is_free(p(-50.0, 0.0, 0.0), p(-50.0, 0.0, 4.0)),
        "out of the tube"
    );
    assert!(
        !g.segment_is_free(p(20.0, 0.0, 0.0), p(20.0, 0.0, -25.0)),
        "into the ground"
    );
    assert!(
        g.segment_is_free(p(20.0, 0.0, 0.0), p(20.0, 0.0, -19.0)),
        "above the ground"
    );
    assert!(
        !g.segment_is_free(p(10.0, 0.0, 0.0) - DVec3::X, p(10.0, 0.0, 0.0)),
        "ends on the wall"
    );
    assert!(
        g.segment_is_free(p(6.0, 0.0, 0.0), p(6.0, 0.0, 0.0)),
        "a point in free space"
    );
}

#[test]
fn cast_many_matches_cast_without_reallocating() {
    let mut rng = SimRng::new(7);
    let prims = random_scene(&mut rng, 200, DVec3::ZERO);
    let g = Geometry::build(prims).unwrap();
    let rays: Vec<(DVec3, DVec3)> = (0..500)
        .map(|k| random_ray(&mut rng, DVec3::ZERO, k))
        .collect();
    let mut out = Vec::with_capacity(rays.len());
    let ptr = out.as_ptr();
    for _ in 0..3 {
        g.cast_many(&rays, 0.1, 50.0, &mut out);
        assert_eq!(out.len(), rays.len());
        assert_eq!(out.as_ptr(), ptr, "reallocated");
    }
    for (&(o, d), h) in rays.iter().zip(&out) {
        assert_eq!(*h, g.cast(o, d, 0.1, 50.0));
    }
    assert!(out.iter().filter(|h| h.is_some()).count() > 50);
}

#[test]
fn geometry_is_send_sync_and_reports_its_bounds() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Geometry>();
    let prims = vec![
        Primitive::Sphere {
            center: DVec3::new(1.0, 2.0, 3.0),
            radius: 0.5,
        },
        Primitive::Cylinder {
            a: DVec3::ZERO,
            b: DVec3::new(0.0, 0.0, 10.0),
            radius: 2.0,
        },
    ];
    let g = Geometry::with_planes(prims.clone(), vec![(DVec3::ZERO, DVec3::Z)]).unwrap();
    assert_eq!(g.primitives(), &prims[..]);
    let (lo, hi) = g.bounds();
    assert!((lo - DVec3::new(-2.0, -2.0, 0.0)).length() < 1e-12, "{lo}");
    assert!((hi - DVec3::new(2.0, 2.5, 10.0)).length() < 1e-12, "{hi}");
}

#[test]
fn samples_lie_on_the_surface_inside_the_bounds_and_are_area_uniform() {
    let prims = [
        Primitive::Triangle {
            a: DVec3::new(1.0, 0.0, 0.0),
            b: DVec3::new(4.0, 1.0, 0.0),
            c: DVec3::new(2.0, 3.0, 1.0),
        },
        Primitive::Sphere {
            center: DVec3::new(1.0, 2.0, 3.0),
            radius: 2.0,
        },
        Primitive::Cylinder {
            a: DVec3::new(0.0, 0.0, 0.0),
            b: DVec3::new(1.0, 2.0, 6.0),
            radius: 0.7,
        },
        Primitive::Disk {
            center: DVec3::new(-1.0, 0.0, 2.0),
            normal: DVec3::new(1.0, 1.0, 0.0),
            radius: 0.3,
        },
    ];
    let areas = [
        0.5 * DVec3::new(3.0, 1.0, 0.0)
            .cross(DVec3::new(1.0, 3.0, 1.0))
            .length(),
        4.0 * PI * 4.0,
        2.0 * PI * 0.7 * 41f64.sqrt(),
        PI * 0.09,
    ];
    let mut rng = SimRng::new(8);
    for (p, area) in prims.iter().zip(areas) {
        assert!((p.area() - area).abs() < 1e-12 * area, "{p:?}");
        let (lo, hi) = p.bounds();
        let n = 20_000;
        let mut mean = DVec3::ZERO;
        let mut mean_sq = 0.0;
        for _ in 0..n {
            let s = p.sample(rng.uniform(), rng.uniform());
            assert!(
                s.cmpge(lo - 1e-12).all() && s.cmple(hi + 1e-12).all(),
                "{p:?}: {s} outside bounds"
            );
            assert!(on_surface(p, s), "{p:?}: {s} is not on the surface");
            mean += s / n as f64;
            if let Primitive::Disk { center, .. } = *p {
                mean_sq += (s - center).length_squared() / n as f64;
            }
        }
        match *p {
            Primitive::Triangle { a, b, c } => assert!((mean - (a + b + c) / 3.0).length() < 0.03),
            Primitive::Sphere { center, .. } => assert!((mean - center).length() < 0.05),
            Primitive::Cylinder { a, b, .. } => assert!((mean - (a + b) / 2.0).length() < 0.05),
            Primitive::Disk { center, radius, .. } => {
                assert!((mean - center).length() < 0.01);
                assert!((mean_sq - radius * radius / 2.0).abs() < 0.01 * radius * radius);
            }
        }
    }
}

/// Analytic distance of `s` from the surface is zero (to 1e-12 m).
fn on_surface(p: &Primitive, s: DVec3) -> bool {
    const EPS: f64 = 1e-12;
    match *p {
        Primitive::Triangle { a, b, c } => {
            let n = (b - a).cross(c - a).normalize();
            // Barycentric coordinates by sub-triangle areas.
            let area = |x: DVec3, y: DVec3, z: DVec3| (y - x).cross(z - x).dot(n);
            let total = area(a, b, c);
            let (u, v, w) = (
                area(s, b, c) / total,
                area(a, s, c) / total,
                area(a, b, s) / total,
            );
            (s - a).dot(n).abs() < EPS && u >= -EPS && v >= -EPS && w >= -EPS
        }
        Primitive::Sphere { center, radius } => ((s - center).length() - radius).abs() < EPS,
        Primitive::Cylinder { a, b, radius } => {
            let w = (b - a).normalize();
            let axial = (s - a).dot(w);
            let radial = ((s - a) - w * axial).length();
            (radial - radius).abs() < EPS && axial >= -EPS && axial <= (b - a).length() + EPS
        }
        Primitive::Disk {
            center,
            normal,
            radius,
        } => {
            (s - center).dot(normal.normalize()).abs() < EPS
                && (s - center).length() <= radius + EPS
        }
    }
}
