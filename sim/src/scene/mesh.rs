//! Builders of scene surfaces out of primitives: quads, boxes, tubes along a centre line.

use glam::DVec3;

use crate::raycast::Primitive;

/// Collects the primitives of a scene.
#[derive(Debug, Default)]
pub struct MeshBuilder {
    pub primitives: Vec<Primitive>,
}

/// A sample of a centre line with its frame: `side` and `up` are unit and orthogonal to the
/// tangent; `s` is the arc length from the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Station {
    pub s: f64,
    pub center: DVec3,
    pub tangent: DVec3,
    pub side: DVec3,
    pub up: DVec3,
}

impl MeshBuilder {
    pub fn triangle(&mut self, a: DVec3, b: DVec3, c: DVec3) {
        if (b - a).cross(c - a).length_squared() > 1e-18 {
            self.primitives.push(Primitive::Triangle { a, b, c });
        }
    }

    /// A planar quad a-b-c-d (in order around its edge).
    pub fn quad(&mut self, a: DVec3, b: DVec3, c: DVec3, d: DVec3) {
        self.triangle(a, b, c);
        self.triangle(a, c, d);
    }

    /// The six faces of an axis-aligned box (seen from inside and outside alike).
    pub fn axis_box(&mut self, min: DVec3, max: DVec3) {
        self.oriented_box((min + max) / 2.0, DVec3::X, DVec3::Y, (max - min) / 2.0);
    }

    /// A box given by its centre, its two horizontal unit axes and its half sizes.
    pub fn oriented_box(&mut self, center: DVec3, along: DVec3, across: DVec3, half: DVec3) {
        let up = along.cross(across).normalize();
        let corner = |i: f64, j: f64, k: f64| {
            center + along * (i * half.x) + across * (j * half.y) + up * (k * half.z)
        };
        let c = [
            corner(-1.0, -1.0, -1.0),
            corner(1.0, -1.0, -1.0),
            corner(1.0, 1.0, -1.0),
            corner(-1.0, 1.0, -1.0),
            corner(-1.0, -1.0, 1.0),
            corner(1.0, -1.0, 1.0),
            corner(1.0, 1.0, 1.0),
            corner(-1.0, 1.0, 1.0),
        ];
        for [a, b, cc, d] in [
            [0, 1, 2, 3],
            [4, 5, 6, 7],
            [0, 1, 5, 4],
            [1, 2, 6, 5],
            [2, 3, 7, 6],
            [3, 0, 4, 7],
        ] {
            self.quad(c[a], c[b], c[cc], c[d]);
        }
    }

    /// A vertical wall from `a` to `b` on the floor at height `z0`, `height` high, with an
    /// optional door (centre distance from `a`, width, height) left open.
    pub fn wall(
        &mut self,
        a: DVec3,
        b: DVec3,
        z0: f64,
        height: f64,
        door: Option<(f64, f64, f64)>,
    ) {
        let length = (b - a).length();
        if length <= 0.0 {
            return;
        }
        let dir = (b - a) / length;
        let at = |s: f64, z: f64| DVec3::new(a.x + dir.x * s, a.y + dir.y * s, z);
        let mut panel = |s0: f64, s1: f64, z_lo: f64, z_hi: f64| {
            if s1 > s0 && z_hi > z_lo {
                self.quad(at(s0, z_lo), at(s1, z_lo), at(s1, z_hi), at(s0, z_hi));
            }
        };
        match door {
            None => panel(0.0, length, z0, z0 + height),
            Some((center, width, door_height)) => {
                let (d0, d1) = (center - width / 2.0, center + width / 2.0);
                panel(0.0, d0.max(0.0), z0, z0 + height);
                panel(d1.min(length), length, z0, z0 + height);
                panel(d0.max(0.0), d1.min(length), z0 + door_height, z0 + height);
            }
        }
    }

    /// A tube around the stations: ring `i`, angle `phi` (0 = side, pi/2 = up) has radius
    /// `radius(station, phi)`; `open(station, phi)` leaves a quad out (a side opening).
    pub fn tube(
        &mut self,
        stations: &[Station],
        segments: usize,
        radius: impl Fn(&Station, f64) -> f64,
        open: impl Fn(&Station, f64) -> bool,
    ) {
        let ring = |st: &Station| -> Vec<DVec3> {
            (0..segments)
                .map(|k| {
                    let phi = k as f64 / segments as f64 * std::f64::consts::TAU;
                    let r = radius(st, phi);
                    st.center + (st.side * phi.cos() + st.up * phi.sin()) * r
                })
                .collect()
        };
        let mut previous = match stations.first() {
            Some(st) => ring(st),
            None => return,
        };
        for pair in stations.windows(2) {
            let next = ring(&pair[1]);
            for k in 0..segments {
                let k1 = (k + 1) % segments;
                let phi = (k as f64 + 0.5) / segments as f64 * std::f64::consts::TAU;
                if open(&pair[0], phi) {
                    continue;
                }
                self.quad(previous[k], previous[k1], next[k1], next[k]);
            }
            previous = next;
        }
    }
}

/// Stations every `spacing` metres along a polyline, with frames whose `up` stays as close
/// to world z as the tangent allows.
pub fn stations_along(path: &[DVec3], spacing: f64) -> Vec<Station> {
    let mut stations = Vec::new();
    let mut s_total = 0.0;
    for pair in path.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let length = (b - a).length();
        if length <= 0.0 {
            continue;
        }
        let tangent = (b - a) / length;
        let side = DVec3::Z.cross(tangent).try_normalize().unwrap_or(DVec3::Y);
        let up = tangent.cross(side);
        let steps = (length / spacing).ceil().max(1.0) as usize;
        let first = if stations.is_empty() { 0 } else { 1 };
        for i in first..=steps {
            let f = i as f64 / steps as f64;
            stations.push(Station {
                s: s_total + f * length,
                center: a + (b - a) * f,
                tangent,
                side,
                up,
            });
        }
        s_total += length;
    }
    stations
}

/// Smooth deterministic noise in [-1, 1]: a sum of sines with phases from `seed`.
#[derive(Debug, Clone)]
pub struct SmoothNoise {
    terms: Vec<(f64, f64, f64, f64)>,
}

impl SmoothNoise {
    /// `wavelengths` in the units of the first coordinate; the second coordinate is an angle.
    pub fn new(rng: &mut crate::SimRng, wavelengths: &[f64], angular_orders: &[f64]) -> Self {
        let mut terms = Vec::new();
        for &w in wavelengths {
            for &k in angular_orders {
                terms.push((
                    std::f64::consts::TAU / w,
                    k,
                    rng.range(0.0, 6.3),
                    rng.range(0.5, 1.0),
                ));
            }
        }
        Self { terms }
    }

    pub fn at(&self, s: f64, phi: f64) -> f64 {
        let total: f64 = self.terms.iter().map(|t| t.3).sum();
        if total == 0.0 {
            return 0.0;
        }
        self.terms
            .iter()
            .map(|&(f, k, p, a)| a * (f * s + k * phi + p).sin())
            .sum::<f64>()
            / total
    }
}
