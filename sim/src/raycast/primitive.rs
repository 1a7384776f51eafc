//! Scene primitives: what the user builds a scene from, and the prepared form that the
//! traversal intersects (all in f64, so that ranges stay exact far from the origin).

use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// Coordinates beyond this magnitude (metres) are rejected: the BVH keeps f32 boxes
/// relative to the scene centre, and a scene this large is certainly a unit mistake.
pub(crate) const MAX_COORDINATE: f64 = 1e12;

/// Barycentric slack of the triangle test: shared edges overlap by this fraction of an
/// edge (sub-nanometre for metre-sized triangles), so that a ray through an edge or a
/// vertex of a closed mesh never slips between its two triangles.
const TRIANGLE_EDGE_SLACK: f64 = 1e-10;

/// One piece of scene geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    /// A triangle (both sides hit).
    Triangle { a: DVec3, b: DVec3, c: DVec3 },
    /// A sphere surface (hit from outside or inside).
    Sphere { center: DVec3, radius: f64 },
    /// An open finite cylinder surface between the axis end points a and b (no caps; hit
    /// from outside or inside).
    Cylinder { a: DVec3, b: DVec3, radius: f64 },
    /// A flat disk (both sides): what an imported map point becomes (a surfel). The
    /// normal need not be unit length, only non-zero.
    Disk {
        center: DVec3,
        normal: DVec3,
        radius: f64,
    },
}

impl Primitive {
    /// Axis-aligned bounding box `(min, max)`; exact (tight) for every kind.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        match *self {
            Primitive::Triangle { a, b, c } => (a.min(b).min(c), a.max(b).max(c)),
            Primitive::Sphere { center, radius } => {
                let r = DVec3::splat(radius.abs());
                (center - r, center + r)
            }
            Primitive::Cylinder { a, b, radius } => {
                let w = (b - a).normalize_or_zero();
                let e = disk_extent(w, radius.abs());
                (a.min(b) - e, a.max(b) + e)
            }
            Primitive::Disk {
                center,
                normal,
                radius,
            } => {
                let e = disk_extent(normal.normalize_or_zero(), radius.abs());
                (center - e, center + e)
            }
        }
    }

    /// True if every number in the primitive is finite.
    pub fn is_finite(&self) -> bool {
        match *self {
            Primitive::Triangle { a, b, c } => a.is_finite() && b.is_finite() && c.is_finite(),
            Primitive::Sphere { center, radius } => center.is_finite() && radius.is_finite(),
            Primitive::Cylinder { a, b, radius } => {
                a.is_finite() && b.is_finite() && radius.is_finite()
            }
            Primitive::Disk {
                center,
                normal,
                radius,
            } => center.is_finite() && normal.is_finite() && radius.is_finite(),
        }
    }

    /// Surface area (m^2), for sampling.
    pub fn area(&self) -> f64 {
        match *self {
            Primitive::Triangle { a, b, c } => 0.5 * (b - a).cross(c - a).length(),
            Primitive::Sphere { radius, .. } => 4.0 * PI * radius * radius,
            Primitive::Cylinder { a, b, radius } => TAU * radius * (b - a).length(),
            Primitive::Disk { radius, .. } => PI * radius * radius,
        }
    }

    /// A point on the surface from two uniform numbers in [0,1) (area-uniform), for
    /// exporting a scene as a point cloud.
    pub fn sample(&self, u: f64, v: f64) -> DVec3 {
        match *self {
            Primitive::Triangle { a, b, c } => {
                let su = u.sqrt();
                a * (1.0 - su) + b * (su * (1.0 - v)) + c * (su * v)
            }
            Primitive::Sphere { center, radius } => {
                let z = 1.0 - 2.0 * u;
                let s = (1.0 - z * z).max(0.0).sqrt();
                let (sin, cos) = (TAU * v).sin_cos();
                center + radius * DVec3::new(s * cos, s * sin, z)
            }
            Primitive::Cylinder { a, b, radius } => {
                let axis = b - a;
                let (e1, e2) = axis.normalize().any_orthonormal_pair();
                let (sin, cos) = (TAU * v).sin_cos();
                a + axis * u + radius * (e1 * cos + e2 * sin)
            }
            Primitive::Disk {
                center,
                normal,
                radius,
            } => {
                let (e1, e2) = normal.normalize().any_orthonormal_pair();
                let r = radius * u.sqrt();
                let (sin, cos) = (TAU * v).sin_cos();
                center + r * (e1 * cos + e2 * sin)
            }
        }
    }

    /// Why the (finite) primitive cannot be ray cast, if it cannot.
    pub(crate) fn degeneracy(&self) -> Option<&'static str> {
        let (lo, hi) = self.bounds();
        if !(lo.abs().max_element() <= MAX_COORDINATE && hi.abs().max_element() <= MAX_COORDINATE) {
            return Some("coordinates beyond 1e12 m");
        }
        match *self {
            Primitive::Triangle { a, b, c } => {
                let (e1, e2) = (b - a, c - a);
                let n = e1.cross(e2).length();
                // Zero area, or so thin (sin of its angle below 1e-14) that it is a line.
                if !(n > 1e-14 * e1.length() * e2.length()) {
                    return Some("zero-area triangle");
                }
            }
            Primitive::Sphere { radius, .. } => {
                if !(radius > 0.0) {
                    return Some("sphere radius <= 0");
                }
            }
            Primitive::Cylinder { a, b, radius } => {
                if !(radius > 0.0) {
                    return Some("cylinder radius <= 0");
                }
                if !((b - a).length() > 0.0) {
                    return Some("zero-length cylinder");
                }
            }
            Primitive::Disk { normal, radius, .. } => {
                if !(radius > 0.0) {
                    return Some("disk radius <= 0");
                }
                if !normal_is_usable(normal) {
                    return Some("zero disk normal");
                }
            }
        }
        None
    }
}

/// A normal that normalises to a finite unit vector.
pub(crate) fn normal_is_usable(n: DVec3) -> bool {
    let len = n.length();
    len > 0.0 && (1.0 / len).is_finite()
}

/// Half extent per axis of a disk of radius r with unit normal n.
fn disk_extent(n: DVec3, r: f64) -> DVec3 {
    r * (DVec3::ONE - n * n).max(DVec3::ZERO).map(f64::sqrt)
}

/// The form the traversal intersects: edges and unit axes precomputed.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Prepared {
    Triangle {
        a: DVec3,
        e1: DVec3,
        e2: DVec3,
    },
    Sphere {
        center: DVec3,
        radius: f64,
    },
    Cylinder {
        a: DVec3,
        axis: DVec3,
        length: f64,
        radius: f64,
    },
    Disk {
        center: DVec3,
        normal: DVec3,
        radius: f64,
    },
}

impl Prepared {
    pub(crate) fn new(p: &Primitive) -> Self {
        match *p {
            Primitive::Triangle { a, b, c } => Prepared::Triangle {
                a,
                e1: b - a,
                e2: c - a,
            },
            Primitive::Sphere { center, radius } => Prepared::Sphere { center, radius },
            Primitive::Cylinder { a, b, radius } => {
                let length = (b - a).length();
                Prepared::Cylinder {
                    a,
                    axis: (b - a) / length,
                    length,
                    radius,
                }
            }
            Primitive::Disk {
                center,
                normal,
                radius,
            } => Prepared::Disk {
                center,
                normal: normal.normalize(),
                radius,
            },
        }
    }

    /// The smallest ray parameter t > tmin at which origin + t*dir meets the surface, or
    /// infinity.
    #[inline(always)]
    pub(crate) fn intersect(&self, o: DVec3, d: DVec3, tmin: f64) -> f64 {
        match *self {
            Prepared::Triangle { a, e1, e2 } => triangle(o, d, a, e1, e2, tmin),
            Prepared::Sphere { center, radius } => sphere(o, d, center, radius, tmin),
            Prepared::Cylinder {
                a,
                axis,
                length,
                radius,
            } => cylinder(o, d, a, axis, length, radius, tmin),
            Prepared::Disk {
                center,
                normal,
                radius,
            } => disk(o, d, center, normal, radius, tmin),
        }
    }

    /// Unit surface normal at `p` (a point on the surface), facing against `dir`.
    #[inline]
    pub(crate) fn normal_at(&self, p: DVec3, dir: DVec3) -> DVec3 {
        let n = match *self {
            Prepared::Triangle { e1, e2, .. } => e1.cross(e2).normalize(),
            Prepared::Sphere { center, .. } => (p - center).normalize(),
            Prepared::Cylinder { a, axis, .. } => {
                let f = p - a;
                (f - axis * f.dot(axis)).normalize()
            }
            Prepared::Disk { normal, .. } => normal,
        };
        facing(n, dir)
    }
}

/// `n` flipped, if needed, to face against `dir` (towards the ray origin).
#[inline]
pub(crate) fn facing(n: DVec3, dir: DVec3) -> DVec3 {
    if n.dot(dir) > 0.0 {
        -n
    } else {
        n
    }
}

/// Möller-Trumbore in f64, both sides; the division is deferred until the barycentric
/// tests have passed.
#[inline(always)]
fn triangle(o: DVec3, d: DVec3, a: DVec3, e1: DVec3, e2: DVec3, tmin: f64) -> f64 {
    let p = d.cross(e2);
    let det = e1.dot(p);
    // Work with |det|: the barycentric numerators take the sign of det.
    let sign = 1.0f64.copysign(det);
    let adet = det.abs();
    let s = o - a;
    let u = s.dot(p) * sign;
    let slack = TRIANGLE_EDGE_SLACK * adet;
    if !(u >= -slack && u <= adet + slack) {
        return f64::INFINITY;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * sign;
    if !(v >= -slack && u + v <= adet + slack) || adet == 0.0 {
        return f64::INFINITY;
    }
    let t = e2.dot(q) / det;
    if t > tmin {
        t
    } else {
        f64::INFINITY
    }
}

/// Ray against a sphere surface, for a unit direction: one square root, no division.
/// Ranges are exact to a few ulps of the distance to the centre.
#[inline(always)]
fn sphere(o: DVec3, d: DVec3, center: DVec3, r: f64, tmin: f64) -> f64 {
    let f = o - center;
    let b = f.dot(d);
    // Closest approach of the line to the centre, for a precise discriminant.
    let g = f - d * b;
    let disc = r * r - g.length_squared();
    if !(disc >= 0.0) {
        return f64::INFINITY;
    }
    let sq = disc.sqrt();
    let (t1, t2) = (-b - sq, -b + sq);
    if t1 > tmin {
        t1
    } else if t2 > tmin {
        t2
    } else {
        f64::INFINITY
    }
}

/// Ray against an open finite cylinder (axis from `base` along unit `w` for `h` metres):
/// one square root and one division, and neither for a miss.
#[inline(always)]
fn cylinder(o: DVec3, d: DVec3, base: DVec3, w: DVec3, h: f64, r: f64, tmin: f64) -> f64 {
    let f = o - base;
    let (fw, dw) = (f.dot(w), d.dot(w));
    let fp = f - w * fw;
    let dp = d - w * dw;
    let a = dp.length_squared();
    let b = fp.dot(dp);
    let c = fp.length_squared() - r * r;
    let disc = b * b - a * c;
    if !(disc >= 0.0) || !(a > 1e-300) {
        // A miss, or parallel to the axis: an open tube is never crossed.
        return f64::INFINITY;
    }
    let sq = disc.sqrt();
    let inv_a = 1.0 / a;
    for t in [(-b - sq) * inv_a, (-b + sq) * inv_a] {
        if t > tmin {
            let s = fw + t * dw;
            if (0.0..=h).contains(&s) {
                return t;
            }
        }
    }
    f64::INFINITY
}

/// Ray against a disk (both sides) with unit normal `n`.
#[inline(always)]
fn disk(o: DVec3, d: DVec3, center: DVec3, n: DVec3, r: f64, tmin: f64) -> f64 {
    let denom = d.dot(n);
    if denom == 0.0 {
        return f64::INFINITY;
    }
    let t = (center - o).dot(n) / denom;
    if !(t > tmin) {
        return f64::INFINITY;
    }
    let p = o + d * t - center;
    if p.length_squared() <= r * r {
        t
    } else {
        f64::INFINITY
    }
}

/// Ray against an infinite plane through `p0` with unit normal `n` (both sides).
#[inline(always)]
pub(crate) fn plane(o: DVec3, d: DVec3, p0: DVec3, n: DVec3, tmin: f64) -> f64 {
    let denom = d.dot(n);
    if denom == 0.0 {
        return f64::INFINITY;
    }
    let t = (p0 - o).dot(n) / denom;
    if t > tmin {
        t
    } else {
        f64::INFINITY
    }
}
