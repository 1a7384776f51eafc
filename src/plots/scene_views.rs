use std::path::Path;

use aeos_sim::scene::Scene;
use glam::DVec3;
use plotters::prelude::*;

use super::{colour_bar, legend, viridis, MapView};

const PATH: RGBColor = RGBColor(220, 30, 30);

/// The scene from above, cut 1 m above the flight (so that roofs and canopy do not hide it):
/// surface points shaded by height, the flight path in red.
pub fn top_view(scene: &Scene, out: &Path) -> anyhow::Result<()> {
    let (min, max) = path_bounds(&scene.path, 25.0);
    let area = (max.x - min.x) * (max.y - min.y);
    // About two million samples whatever the scene's size.
    let spacing = (area * 4.0 / 2.0e6).sqrt().clamp(0.05, 2.0);
    let points = scene.sample_points(spacing, 7);
    let cut = scene
        .path
        .iter()
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max)
        + 1.0;
    let below: Vec<DVec3> = points
        .into_iter()
        .filter(|p| p.z < cut && p.x >= min.x && p.x <= max.x && p.y >= min.y && p.y <= max.y)
        .collect();
    let (z_lo, z_hi) = height_range(&below);
    let z_hi = z_hi.max(z_lo + 0.1);
    let shade = |z: f64| viridis((z - z_lo) / (z_hi - z_lo));
    // What there is to see: the surface near the path, and the path.
    let seen = below.iter().chain(&scene.path).map(|p| (p.x, p.y));
    let bounds = super::bounds(seen, 1.0).unwrap_or(((min.x, min.y), (max.x, max.y)));
    let mut view = MapView::new(bounds, 1200, 1000);
    let corner = view.legend_corner(scene.path.iter().map(|p| (p.x, p.y)), 2);
    let title = format!("Scene {} from above", scene.name);
    let subtitle = format!(
        "surface below {cut:.1} m (1 m above the highest point of the flight), shaded by height; \
         {:.0} m path at {:.1} m/s",
        path_length(&scene.path),
        scene.speed
    );
    super::draw_png(out, view.size, |root| {
        let (main, bar) = view.split(root, &title, &subtitle)?;
        let mut chart = view.chart(&main)?;
        chart.draw_series(
            below
                .iter()
                .map(|p| Pixel::new((p.x, p.y), shade(p.z).mix(0.35))),
        )?;
        draw_path(&mut chart, &scene.path, 2)?;
        legend(&mut chart, corner)?;
        colour_bar(
            &bar,
            (z_lo, z_hi),
            "surface height z [m]",
            view.bar(),
            shade,
        )?;
        Ok(())
    })
}

/// What [`scan_view`] says about the scan it draws.
pub struct ScanLabels<'a> {
    pub scene: &'a str,
    pub sensor: &'a str,
    pub rotor_speed_rad_s: f64,
    /// The scan's duration, ms.
    pub period_ms: f64,
}

/// One scan in the world frame from above, each point coloured by its time in the scan
/// (`points`' second member, 0 at the start and 1 at the end), the sensor's positions during
/// the scan in red.
pub fn scan_view(
    points: &[(DVec3, f64)],
    sensor_track: &[DVec3],
    labels: &ScanLabels<'_>,
    out: &Path,
) -> anyhow::Result<()> {
    let Some(bounds) = super::bounds(points.iter().map(|(p, _)| (p.x, p.y)), 1.0) else {
        anyhow::bail!("the scan has no points to draw");
    };
    let mut view = MapView::new(bounds, 1000, 1000);
    let corner = view.legend_corner(points.iter().map(|(p, _)| (p.x, p.y)), 2);
    let period = labels.period_ms;
    let colour = |ms: f64| viridis(ms / period.max(1e-9));
    let title = format!("One {} scan in {} from above", labels.sensor, labels.scene);
    let subtitle = format!(
        "{} points in the world frame coloured by their time in the {period:.0} ms scan; \
         rotor at {:.1} rad/s",
        points.len(),
        labels.rotor_speed_rad_s
    );
    super::draw_png(out, view.size, |root| {
        let (main, bar) = view.split(root, &title, &subtitle)?;
        let mut chart = view.chart(&main)?;
        chart.draw_series(
            points
                .iter()
                .map(|(p, t)| Circle::new((p.x, p.y), 1, colour(t * period).filled())),
        )?;
        draw_path(&mut chart, sensor_track, 3)?;
        legend(&mut chart, corner)?;
        colour_bar(
            &bar,
            (0.0, period),
            "time in the scan [ms]",
            view.bar(),
            colour,
        )?;
        Ok(())
    })
}

/// A path in red, its start as a black dot, both in the legend.
fn draw_path(
    chart: &mut super::MapChart<'_, '_>,
    path: &[DVec3],
    width: u32,
) -> anyhow::Result<()> {
    let style = PATH.stroke_width(width);
    chart
        .draw_series(LineSeries::new(path.iter().map(|p| (p.x, p.y)), style))?
        .label(if width > 2 {
            "sensor during the scan"
        } else {
            "flight path"
        })
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
    if let Some(start) = path.first() {
        chart
            .draw_series(std::iter::once(Circle::new(
                (start.x, start.y),
                6,
                BLACK.filled(),
            )))?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 12, y), 5, BLACK.filled()));
    }
    Ok(())
}

fn path_length(path: &[DVec3]) -> f64 {
    path.windows(2).map(|w| (w[1] - w[0]).length()).sum()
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
