//! Point-cloud maps as surfaces: each point a disk oriented by its neighbours.

use std::collections::HashMap;

use glam::DVec3;

use crate::raycast::Primitive;

/// Disks for map points: normal from the smallest principal axis of the points within one
/// voxel and its neighbours, radius 0.8 x the mean spacing there (so neighbouring disks
/// overlap and rays do not slip between them).
pub fn surfels(points: &[DVec3]) -> Vec<Primitive> {
    let voxel = 0.5;
    let key = |p: DVec3| {
        (
            (p.x / voxel).floor() as i64,
            (p.y / voxel).floor() as i64,
            (p.z / voxel).floor() as i64,
        )
    };
    let mut cells: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for (i, &p) in points.iter().enumerate() {
        cells.entry(key(p)).or_default().push(i);
    }
    let mut disks = Vec::with_capacity(points.len());
    for &p in points {
        let (kx, ky, kz) = key(p);
        let mut neighbours = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = cells.get(&(kx + dx, ky + dy, kz + dz)) {
                        neighbours.extend(list.iter().map(|&j| points[j]));
                    }
                }
            }
        }
        let near: Vec<DVec3> = neighbours
            .into_iter()
            .filter(|q| (*q - p).length_squared() < voxel * voxel)
            .collect();
        let (normal, spacing) = local_plane(p, &near);
        disks.push(Primitive::Disk {
            center: p,
            normal,
            radius: (0.8 * spacing).clamp(0.02, 0.5),
        });
    }
    disks
}

/// The normal of the points around `p` and their mean spacing.
fn local_plane(p: DVec3, near: &[DVec3]) -> (DVec3, f64) {
    if near.len() < 3 {
        return (DVec3::Z, 0.1);
    }
    let n = near.len() as f64;
    let mean = near.iter().copied().sum::<DVec3>() / n;
    let mut c = [[0.0f64; 3]; 3];
    for q in near {
        let d = (*q - mean).to_array();
        for i in 0..3 {
            for j in 0..3 {
                c[i][j] += d[i] * d[j] / n;
            }
        }
    }
    let normal = smallest_eigenvector(c);
    // Points within the 0.5 m ball: area pi r^2 shared among them.
    let spacing = (std::f64::consts::PI * 0.25 / n).sqrt();
    let _ = p;
    (normal, spacing)
}

/// Eigenvector of the smallest eigenvalue of a symmetric 3x3 matrix (inverse iteration).
fn smallest_eigenvector(c: [[f64; 3]; 3]) -> DVec3 {
    let m = glam::DMat3::from_cols_array_2d(&c);
    let trace = c[0][0] + c[1][1] + c[2][2];
    let shifted = m + glam::DMat3::IDENTITY * (1e-9 * trace.max(1e-12));
    let inverse = shifted.inverse();
    if !inverse.is_finite() {
        return DVec3::Z;
    }
    let mut v = DVec3::new(0.577, 0.577, 0.577);
    for _ in 0..20 {
        v = (inverse * v).try_normalize().unwrap_or(DVec3::Z);
    }
    v
}
