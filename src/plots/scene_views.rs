use std::path::Path;

use aeos_sim::scene::Scene;
use glam::DVec3;

use super::canvas::{colormap, Canvas};

const BACKGROUND: [u8; 3] = [250, 250, 250];
const PATH: [u8; 3] = [220, 30, 30];

/// The scene from above, cut 1 m above the flight (so that roofs and canopy do not hide it):
/// surface points shaded by height, the flight path in red.
pub fn top_view(scene: &Scene, out: &Path) -> anyhow::Result<()> {
    let (min, max) = path_bounds(&scene.path, 25.0);
    let area = (max.x - min.x) * (max.y - min.y);
    // About two million samples whatever the scene's size.
    let spacing = (area * 4.0 / 2.0e6).sqrt().clamp(0.05, 2.0);
    let points = scene.sample_points(spacing, 7);
    let mut canvas = Canvas::fit((min.x, min.y), (max.x, max.y), 1600, BACKGROUND);
    let cut = scene
        .path
        .iter()
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max)
        + 1.0;
    let below: Vec<DVec3> = points.into_iter().filter(|p| p.z < cut).collect();
    let (z_lo, z_hi) = height_range(&below);
    for p in &below {
        if p.x < min.x || p.x > max.x || p.y < min.y || p.y > max.y {
            continue;
        }
        let t = (p.z - z_lo) / (z_hi - z_lo).max(1e-6);
        canvas.splat(p.x, p.y, colormap(t), 0.25);
    }
    let path: Vec<(f64, f64)> = scene.path.iter().map(|p| (p.x, p.y)).collect();
    canvas.polyline(&path, 1, PATH);
    canvas.save_png(out)
}

/// One scan in the world frame from above, each point coloured by its time in the scan
/// (dark: start, yellow: end), the sensor's positions during the scan in red.
pub fn scan_view(
    points: &[(DVec3, f64)],
    sensor_track: &[DVec3],
    out: &Path,
) -> anyhow::Result<()> {
    let mut min = DVec3::splat(f64::INFINITY);
    let mut max = DVec3::splat(f64::NEG_INFINITY);
    for (p, _) in points {
        min = min.min(*p);
        max = max.max(*p);
    }
    if !min.is_finite() {
        anyhow::bail!("the scan has no points to draw");
    }
    let pad = DVec3::splat(1.0);
    let mut canvas = Canvas::fit(
        (min.x - pad.x, min.y - pad.y),
        (max.x + pad.x, max.y + pad.y),
        1000,
        BACKGROUND,
    );
    for (p, t) in points {
        canvas.dot(p.x, p.y, 1, colormap(*t));
    }
    let track: Vec<(f64, f64)> = sensor_track.iter().map(|p| (p.x, p.y)).collect();
    canvas.polyline(&track, 2, PATH);
    canvas.save_png(out)
}

fn path_bounds(path: &[DVec3], margin: f64) -> (DVec3, DVec3) {
    let mut min = DVec3::splat(f64::INFINITY);
    let mut max = DVec3::splat(f64::NEG_INFINITY);
    for p in path {
        min = min.min(*p);
        max = max.max(*p);
    }
    (min - DVec3::splat(margin), max + DVec3::splat(margin))
}

fn height_range(points: &[DVec3]) -> (f64, f64) {
    let mut zs: Vec<f64> = points.iter().map(|p| p.z).collect();
    if zs.is_empty() {
        return (0.0, 1.0);
    }
    zs.sort_by(f64::total_cmp);
    (zs[zs.len() / 50], zs[zs.len() - 1 - zs.len() / 50])
}
