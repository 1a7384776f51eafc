//! The flight's pictures: the trajectory from above coloured by error, the rotor over time,
//! and the last panorama with its uncertainty profile. Each names the scene, policy and
//! sensor it shows.

use std::f64::consts::TAU;
use std::path::Path;

use aeos_panorama::{PanoramaConfig, PanoramaStage};
use aeos_replay::{FlightLog, MessageBuf};
use aeos_types::{
    Accepts, MessageKind, Odometry, Panorama, RegisteredScan, StageCore, PANORAMA_HI_HEIGHT,
    PANORAMA_HI_WIDTH,
};
use plotters::prelude::*;

use super::report::{FlightSeries, FlightSummary};
use crate::plots::{
    axis, colour_bar, decimals_for, draw_png, fixed, legend, quiet_corner, short, ticks, titled,
    viridis, BarLayout, MapView, Ticked, BAR_AREA, GRID, MARGIN, X_LABEL_AREA, Y_LABEL_AREA,
};

const TRUTH: RGBColor = RGBColor(40, 40, 40);
const MEASURED: RGBColor = RGBColor(40, 90, 200);
const COMMANDED: RGBColor = RGBColor(20, 20, 20);
const EMPTY: RGBColor = RGBColor(225, 225, 225);

/// "`what`: scene, policy P, sensor S".
fn title(what: &str, s: &FlightSummary) -> String {
    format!(
        "{what}: {}, policy {}, sensor {}",
        s.scene, s.policy, s.sensor
    )
}

/// The flight in one line: mode, length, duration and APE.
fn flight_line(s: &FlightSummary) -> String {
    let ape = match (s.ape_rmse_m, s.ape_max_m) {
        (Some(rmse), Some(max)) => format!(
            "APE rmse {rmse:.3} m, max {max:.3} m ({} alignment)",
            s.ape_alignment
        ),
        _ => "no APE (no estimate to align)".to_string(),
    };
    format!(
        "{} flight, {:.0} m in {:.1} s; {ape}",
        s.mode, s.length_m, s.duration_s
    )
}

/// The flight's start, s: the first ground-truth pose (the first encoder reading without).
fn start_s(series: &FlightSeries) -> f64 {
    series
        .truth
        .first()
        .map(|s| s.time_s)
        .or_else(|| series.rotor.first().map(|r| r.0))
        .unwrap_or(0.0)
}

/// `trajectory.png`: the aligned estimate's positions coloured by their error, the true path
/// over them as a thin dark line, and the colour bar of the error in m.
pub fn trajectory(
    series: &FlightSeries,
    summary: &FlightSummary,
    path: &Path,
) -> anyhow::Result<()> {
    let truth: Vec<(f64, f64)> = series
        .truth
        .iter()
        .map(|s| (s.position.x, s.position.y))
        .collect();
    let estimate = series.errors.iter().map(|(_, p, _)| (p.x, p.y));
    let Some(bounds) = crate::plots::bounds(truth.iter().copied().chain(estimate), 2.0) else {
        anyhow::bail!("the flight has no ground truth to draw");
    };
    let worst = series.errors.iter().map(|e| e.2).fold(0.0, f64::max);
    let worst = if worst > 0.0 { worst } else { 1.0 };
    let colour = |err: f64| viridis(err / worst);
    let mut view = MapView::new(bounds, 900, 1000);
    let estimate = series.errors.iter().map(|(_, p, _)| (p.x, p.y));
    let corner = view.legend_corner(truth.iter().copied().chain(estimate), 3);
    let title = title("Trajectory from above", summary);
    let subtitle = flight_line(summary);
    draw_png(path, view.size, |root| {
        let (main, bar) = view.split(root, &title, &subtitle)?;
        let mut chart = view.chart(&main)?;
        chart
            .draw_series(
                series
                    .errors
                    .iter()
                    .map(|(_, p, err)| Circle::new((p.x, p.y), 3, colour(*err).filled())),
            )?
            .label("estimate (aligned), coloured by its error")
            .legend(move |(x, y)| Circle::new((x + 12, y), 4, colour(worst * 0.6).filled()));
        // The truth on top, thin, so that it shows through the estimate.
        let truth_style = TRUTH.stroke_width(1);
        chart
            .draw_series(LineSeries::new(truth.iter().copied(), truth_style))?
            .label("ground truth")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], truth_style));
        if let Some(&start) = truth.first() {
            chart
                .draw_series(std::iter::once(Circle::new(start, 6, BLACK.filled())))?
                .label("start")
                .legend(|(x, y)| Circle::new((x + 12, y), 5, BLACK.filled()));
        }
        legend(&mut chart, corner)?;
        colour_bar(&bar, (0.0, worst), "APE error [m]", view.bar(), colour)?;
        Ok(())
    })
}

/// `rotor.png`: the rotor's angle (wrapped to one turn, top) and speed (bottom: commanded
/// and measured) over the flight.
pub fn rotor(series: &FlightSeries, summary: &FlightSummary, path: &Path) -> anyhow::Result<()> {
    if series.rotor.is_empty() {
        anyhow::bail!("the flight has no encoder readings to draw");
    }
    let t0 = start_s(series);
    let t_end = series
        .rotor
        .iter()
        .map(|r| r.0)
        .chain(series.commands.iter().map(|c| c.0))
        .fold(t0, f64::max);
    let times = 0.0..(t_end - t0).max(1e-3);
    let speeds = series
        .rotor
        .iter()
        .map(|r| r.2)
        .chain(series.commands.iter().map(|c| c.1))
        .filter(|w| w.is_finite());
    let (lo, hi) = speeds.fold((0.0f64, 0.0f64), |(lo, hi), w| (lo.min(w), hi.max(w)));
    let pad = ((hi - lo) * 0.08).max(0.5);
    // Headroom above the curves for the legend.
    let speed_range = (lo - pad)..(hi + pad + (hi - lo) * 0.3);
    // The commanded speed holds until the next command: a step line.
    let mut commanded = Vec::with_capacity(series.commands.len() * 2);
    for (i, &(t, w)) in series.commands.iter().enumerate() {
        if i > 0 {
            commanded.push((t - t0, series.commands[i - 1].1));
        }
        commanded.push((t - t0, w));
    }
    if let Some(&(_, w)) = series.commands.last() {
        commanded.push((t_end - t0, w));
    }
    let title = title("Rotor", summary);
    let subtitle = format!(
        "{}; {} motor commands, {} scans without one, mean |speed| {:.2} rad/s",
        summary.mode, summary.commands, summary.dropped, summary.mean_rotor_speed_rad_s
    );
    draw_png(path, (1100, 860), |root| {
        let rest = titled(root, &title, &subtitle)?;
        let height = rest.dim_in_pixel().1;
        let (top, bottom) = rest.split_vertically(height * 45 / 100);
        let (mut angle, mut speed) = crate::plots::rotor_panels(
            &top,
            &bottom,
            times.clone(),
            speed_range.clone(),
            "rotor angle (encoder) [rad]",
        )?;
        angle.draw_series(
            series
                .rotor
                .iter()
                .map(|&(t, a, _)| Circle::new((t - t0, a.rem_euclid(TAU)), 1, MEASURED.filled())),
        )?;

        let measured_style = MEASURED.stroke_width(1);
        speed
            .draw_series(LineSeries::new(
                series.rotor.iter().map(|&(t, _, w)| (t - t0, w)),
                measured_style,
            ))?
            .label("measured (encoder)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], measured_style));
        let commanded_style = COMMANDED.stroke_width(2);
        speed
            .draw_series(DashedLineSeries::new(
                commanded.iter().copied(),
                8,
                5,
                commanded_style,
            ))?
            .label("commanded (controller)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], commanded_style));
        let drawn = series.rotor.iter().map(|&(t, _, w)| (t - t0, w));
        legend(
            &mut speed,
            quiet_corner(drawn.chain(commanded.iter().copied()), &times, &speed_range),
        )?;
        Ok(())
    })
}

/// `panorama.png`: the high-resolution depth panorama at the last pose, rebuilt from the
/// logged registered scans by the panorama stage's own code, and under it the last
/// uncertainty profile over rotor angle.
pub fn panorama(
    log_path: &Path,
    series: &FlightSeries,
    summary: &FlightSummary,
    path: &Path,
) -> anyhow::Result<()> {
    let log = FlightLog::open(log_path)?;
    let mut stage = PanoramaStage::new(PanoramaConfig::default())?;
    let mut buf = MessageBuf::new(MessageKind::Odometry);
    let mut last_odometry: Option<Odometry> = None;
    for record in log.raw_records(Some(&[MessageKind::RegisteredScan, MessageKind::Odometry])) {
        let Ok(record) = record else { continue };
        buf.fill(record.kind, &record.data);
        match record.kind {
            MessageKind::RegisteredScan => {
                if let Some(scan) = buf.view::<RegisteredScan>() {
                    stage.accept(scan);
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
    stage.step(&odometry, &mut pano, &aeos_types::NoClock)?;
    let at_s = odometry.time_ns as f64 * 1e-9 - start_s(series);

    // Depth up to a round number above nearly all of it; farther is drawn as that.
    let mut depths: Vec<f32> = pano.depth_hi.iter().copied().filter(|d| *d > 0.0).collect();
    depths.sort_by(f32::total_cmp);
    let far = depths
        .get(depths.len().saturating_sub(1 + depths.len() / 50))
        .map_or(20.0, |d| *d as f64);
    let far = ((far / 5.0).ceil() * 5.0).max(5.0);
    let colour = |d: f64| viridis(1.0 - d / far);
    let (w, h) = (PANORAMA_HI_WIDTH, PANORAMA_HI_HEIGHT);
    let (deg_u, deg_v) = (360.0 / w as f64, 180.0 / h as f64);

    let title = title(
        &format!("Panorama at the last pose (t = {at_s:.1} s)"),
        summary,
    );
    let subtitle = format!(
        "range to the nearest surface per 1\u{b0} bin around the body, from the LIO's registered scans; \
         grey: nothing seen; {} flight",
        summary.mode
    );
    let (pano_w, pano_h) = (900, 450);
    let pano_block = MARGIN * 2 + pano_h + X_LABEL_AREA;
    let profile_block = 330;
    let width = Y_LABEL_AREA + 2 * MARGIN + pano_w + BAR_AREA;
    let height = crate::plots::TITLE_HEIGHT + pano_block + profile_block;
    draw_png(path, (width, height), |root| {
        let rest = titled(root, &title, &subtitle)?;
        let (upper, lower) = rest.split_vertically(pano_block);
        let (image, bar) = upper.split_horizontally(width - BAR_AREA);
        let mut chart = ChartBuilder::on(&image)
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(
                Ticked::every(-180.0, 180.0, 45.0),
                Ticked::every(-90.0, 90.0, 30.0),
            )?;
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style(ticks())
            .axis_desc_style(axis())
            .x_desc("azimuth in the body frame [deg]")
            .y_desc("elevation [deg]")
            .x_label_formatter(&|v| short(*v))
            .y_label_formatter(&|v| short(*v))
            .draw()?;
        chart.draw_series((0..h).flat_map(|v| {
            let pano = &pano;
            (0..w).map(move |u| {
                let depth = pano.depth_hi[v * w + u];
                let fill = if depth > 0.0 {
                    colour(depth as f64)
                } else {
                    EMPTY
                };
                let azimuth = u as f64 * deg_u - 180.0;
                let elevation = 90.0 - v as f64 * deg_v;
                Rectangle::new(
                    [(azimuth, elevation), (azimuth + deg_u, elevation - deg_v)],
                    fill.filled(),
                )
            })
        }))?;
        let layout = BarLayout {
            top: MARGIN,
            bottom: MARGIN + X_LABEL_AREA,
        };
        colour_bar(&bar, (0.0, far), "range [m]", layout, colour)?;

        let Some(profile) = &series.last_profile else {
            return Ok(());
        };
        let n = (profile.len as usize).min(profile.values.len());
        let mut samples: Vec<(f64, f64)> = profile.values[..n]
            .iter()
            .enumerate()
            .filter(|(_, u)| u.is_finite() && **u > 0.0)
            .map(|(s, u)| {
                let theta = profile.theta0 + s as f64 * profile.delta_theta;
                (theta.rem_euclid(TAU).to_degrees(), *u)
            })
            .collect();
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (lo, hi) = samples.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), s| {
            (lo.min(s.1), hi.max(s.1))
        });
        if samples.is_empty() {
            return Ok(());
        }
        // U in units of a power of ten, so that the ticks read as plain numbers.
        let exponent = hi.log10().floor();
        let unit = 10f64.powf(exponent);
        let samples: Vec<(f64, f64)> = samples.iter().map(|&(a, u)| (a, u / unit)).collect();
        let (lo, hi) = (lo / unit, hi / unit);
        let pad = ((hi - lo) * 0.15).max(hi * 0.01);
        // Headroom above the curve for the legend.
        let (lo, hi) = ((lo - pad).max(0.0), hi + 4.0 * pad);
        let u_decimals = decimals_for(hi - lo);
        let (plot, _) = lower.split_horizontally(width - BAR_AREA);
        let mut chart = ChartBuilder::on(&plot)
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(Ticked::every(0.0, 360.0, 45.0), lo..hi)?;
        chart
            .configure_mesh()
            .light_line_style(TRANSPARENT)
            .bold_line_style(GRID)
            .label_style(ticks())
            .axis_desc_style(axis())
            .x_desc("rotor angle \u{3b8} [deg]")
            .y_desc(format!("U(\u{3b8}) = tr \u{3a3} [\u{d7}1e{exponent}]"))
            .x_label_formatter(&|v| short(*v))
            .y_label_formatter(&|v| fixed(*v, u_decimals))
            .draw()?;
        let line = COMMANDED.stroke_width(2);
        chart
            .draw_series(LineSeries::new(samples.iter().copied(), line))?
            .label("pose uncertainty U(\u{3b8}) of the last profile")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], line));
        let now = profile.theta0.rem_euclid(TAU).to_degrees();
        let now_style = RGBColor(220, 30, 30).stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                [(now, lo), (now, hi)],
                6,
                4,
                now_style,
            ))?
            .label("rotor angle when it was computed")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], now_style));
        if let Some(best) = samples.iter().min_by(|a, b| a.1.total_cmp(&b.1)) {
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    *best,
                    8,
                    MEASURED.filled(),
                )))?
                .label("lowest U")
                .legend(|(x, y)| TriangleMarker::new((x + 12, y), 6, MEASURED.filled()));
        }
        legend(
            &mut chart,
            quiet_corner(samples.iter().copied(), &(0.0..360.0), &(lo..hi)),
        )?;
        Ok(())
    })
}
