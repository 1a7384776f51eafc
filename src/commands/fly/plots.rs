//! The flight's pictures: the trajectory from above coloured by error, the rotor over time,
//! and the last panorama with its uncertainty profile.

use std::path::Path;

use aeos_panorama::{PanoramaBuilder, PanoramaConfig};
use aeos_pipeline::stages::build_panorama;
use aeos_replay::{FlightLog, MessageBuf};
use aeos_types::{
    MessageKind, Odometry, Panorama, RegisteredScan, PANORAMA_HI_HEIGHT, PANORAMA_HI_WIDTH,
};

use super::report::FlightSeries;
use crate::plots::canvas::{colormap, Canvas};

const BACKGROUND: [u8; 3] = [250, 250, 250];
const GREY: [u8; 3] = [150, 150, 150];

/// `trajectory.png`: the true path in grey, the aligned estimate coloured by its error
/// (blue 0 to red at the largest error).
pub fn trajectory(series: &FlightSeries, path: &Path) -> anyhow::Result<()> {
    let xy: Vec<(f64, f64)> = series
        .truth
        .iter()
        .map(|s| (s.position.x, s.position.y))
        .collect();
    let (min, max) = bounds(&xy, 2.0);
    let mut canvas = Canvas::fit(min, max, 900, BACKGROUND);
    canvas.polyline(&xy, 2, GREY);
    let worst = series.errors.iter().map(|e| e.2).fold(1e-9, f64::max);
    for (_, p, err) in &series.errors {
        canvas.dot(p.x, p.y, 2, colormap(err / worst));
    }
    canvas.save_png(path)
}

/// `rotor.png`: rotor angle (wrapped to one turn, top) and speed (bottom; commanded in
/// black, measured in blue) over the flight.
pub fn rotor(series: &FlightSeries, path: &Path) -> anyhow::Result<()> {
    let (width, panel) = (900.0, 250.0);
    let mut canvas = Canvas::fit((0.0, 0.0), (width, 2.0 * panel + 20.0), 900, BACKGROUND);
    let t0 = series.rotor.first().map_or(0.0, |r| r.0);
    let t1 = series.rotor.last().map_or(1.0, |r| r.0).max(t0 + 1e-3);
    let x = |t: f64| (t - t0) / (t1 - t0) * width;
    let top = panel + 20.0;
    canvas.polyline(&[(0.0, top), (width, top)], 0, GREY);
    canvas.polyline(&[(0.0, top + panel), (width, top + panel)], 0, GREY);
    for (t, angle, _) in &series.rotor {
        let wrapped = angle.rem_euclid(std::f64::consts::TAU);
        canvas.dot(
            x(*t),
            top + wrapped / std::f64::consts::TAU * panel,
            0,
            [40, 90, 200],
        );
    }
    let speed_max = 10.0;
    let y = |w: f64| (w / speed_max * 0.5 + 0.5) * panel;
    canvas.polyline(&[(0.0, y(0.0)), (width, y(0.0))], 0, GREY);
    let measured: Vec<(f64, f64)> = series.rotor.iter().map(|r| (x(r.0), y(r.2))).collect();
    canvas.polyline(&measured, 0, [40, 90, 200]);
    let commanded: Vec<(f64, f64)> = series.commands.iter().map(|c| (x(c.0), y(c.1))).collect();
    canvas.polyline(&commanded, 1, [20, 20, 20]);
    canvas.save_png(path)
}

/// `panorama.png`: the high-resolution depth panorama at the last pose, rebuilt from the
/// logged registered scans by the panorama stage's own code (near = yellow, far = blue,
/// empty = white), and under it the last uncertainty profile over rotor angle.
pub fn panorama(log_path: &Path, series: &FlightSeries, path: &Path) -> anyhow::Result<()> {
    let log = FlightLog::open(log_path)?;
    let mut builder = PanoramaBuilder::new(PanoramaConfig::default())?;
    let mut buf = MessageBuf::new(MessageKind::Odometry);
    let mut last_odometry: Option<Odometry> = None;
    for record in log.raw_records(Some(&[MessageKind::RegisteredScan, MessageKind::Odometry])) {
        let Ok(record) = record else { continue };
        buf.fill(record.kind, &record.data);
        match record.kind {
            MessageKind::RegisteredScan => {
                if let Some(scan) = buf.view::<RegisteredScan>() {
                    builder.push_scan(scan);
                }
            }
            MessageKind::Odometry => last_odometry = buf.view::<Odometry>().copied(),
            _ => {}
        }
    }
    let Some(odometry) = last_odometry else {
        anyhow::bail!(
            "{} has no lio/odometry to draw a panorama at",
            log_path.display()
        );
    };
    let mut pano: Box<Panorama> = bytemuck::zeroed_box();
    build_panorama(&mut builder, &odometry, 0, &mut pano)?;
    let (w, h) = (PANORAMA_HI_WIDTH as f64, PANORAMA_HI_HEIGHT as f64);
    let chart = 90.0;
    let mut canvas = Canvas::fit((0.0, 0.0), (w, h + chart + 5.0), 1080, BACKGROUND);
    for v in 0..PANORAMA_HI_HEIGHT {
        for u in 0..PANORAMA_HI_WIDTH {
            let depth = pano.depth_hi[v * PANORAMA_HI_WIDTH + u];
            let color = if depth > 0.0 {
                colormap(1.0 - (depth as f64 / 20.0).min(1.0))
            } else {
                [255, 255, 255]
            };
            canvas.dot(u as f64 + 0.5, chart + 5.0 + (h - v as f64 - 0.5), 1, color);
        }
    }
    if let Some(profile) = &series.last_profile {
        let values = &profile.values[..(profile.len as usize).min(profile.values.len())];
        let worst = values.iter().copied().fold(1e-300, f64::max).ln();
        let best = values
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .max(1e-300)
            .ln();
        let points: Vec<(f64, f64)> = values
            .iter()
            .enumerate()
            .map(|(s, u)| {
                let theta = profile.theta0 + s as f64 * profile.delta_theta;
                let azimuth = theta.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU * w;
                let level = (u.max(1e-300).ln() - best) / (worst - best).max(1e-9);
                (azimuth, level * chart)
            })
            .collect();
        for (x, y) in points {
            canvas.dot(x, y, 2, [20, 20, 20]);
        }
    }
    canvas.save_png(path)
}

fn bounds(points: &[(f64, f64)], margin: f64) -> ((f64, f64), (f64, f64)) {
    let mut min = (f64::INFINITY, f64::INFINITY);
    let mut max = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for &(x, y) in points {
        min = (min.0.min(x), min.1.min(y));
        max = (max.0.max(x), max.1.max(y));
    }
    if !min.0.is_finite() {
        return ((0.0, 0.0), (1.0, 1.0));
    }
    (
        (min.0 - margin, min.1 - margin),
        (max.0 + margin, max.1 + margin),
    )
}
