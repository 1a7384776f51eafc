//! Per scene: the rotor's angle and speed over the flight under every policy, one colour
//! each, from the flights' `rotor.csv`.

use std::f64::consts::TAU;
use std::path::Path;

use anyhow::Context;
use plotters::prelude::*;

use crate::plots::{draw_png, legend, rotor_panels, titled};

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// (time s since the start, angle rad, speed rad/s) per control period.
pub type RotorSeries = Vec<(f64, f64, f64)>;

/// Writes `rotor.csv`: time since the start, angle and speed, one row per control period.
pub fn write_csv(rotor: &[(f64, f64, f64)], path: &Path) -> anyhow::Result<()> {
    let t0 = rotor.first().map_or(0.0, |r| r.0);
    let mut text = String::from("time_s,rotor_angle_rad,rotor_speed_rad_s\n");
    for &(t, a, w) in rotor {
        text.push_str(&format!("{:.3},{a:.6},{w:.6}\n", t - t0));
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

pub fn read_csv(path: &Path) -> anyhow::Result<RotorSeries> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    text.lines()
        .skip(1)
        .enumerate()
        .map(|(k, line)| {
            let v: Vec<f64> = line
                .split(',')
                .map(|f| f.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("{}: line {}", path.display(), k + 2))?;
            match v[..] {
                [t, a, w] => Ok((t, a, w)),
                _ => anyhow::bail!("{}: line {}: expected 3 fields", path.display(), k + 2),
            }
        })
        .collect()
}

/// `title` names the scene, sensor, part and seed; `series` is one per policy.
pub fn draw(title: &str, series: &[(String, RotorSeries)], path: &Path) -> anyhow::Result<()> {
    let t_end = series
        .iter()
        .flat_map(|(_, s)| s.last().map(|r| r.0))
        .fold(1e-3, f64::max);
    let (lo, hi) = series
        .iter()
        .flat_map(|(_, s)| s.iter().map(|r| r.2))
        .filter(|w| w.is_finite())
        .fold((0.0f64, 0.0f64), |(lo, hi), w| (lo.min(w), hi.max(w)));
    let pad = ((hi - lo) * 0.08).max(0.5);
    let speed_range = (lo - pad)..(hi + pad + (hi - lo) * 0.35);
    let times = 0.0..t_end;
    let subtitle = "rotor angle (wrapped to one turn) and speed from the simulated encoder";
    draw_png(path, (1200, 900), |root| {
        let rest = titled(root, title, subtitle)?;
        let height = rest.dim_in_pixel().1;
        let (top, bottom) = rest.split_vertically(height * 45 / 100);
        let (mut angle, mut speed) = rotor_panels(
            &top,
            &bottom,
            times.clone(),
            speed_range.clone(),
            "rotor angle [rad]",
        )?;
        for (k, (_, s)) in series.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            angle.draw_series(
                s.iter()
                    .map(|&(t, a, _)| Circle::new((t, a.rem_euclid(TAU)), 1, colour.filled())),
            )?;
        }
        for (k, (policy, s)) in series.iter().enumerate() {
            let style = COLOURS[k % COLOURS.len()].stroke_width(2);
            speed
                .draw_series(LineSeries::new(s.iter().map(|&(t, _, w)| (t, w)), style))?
                .label(policy.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
        legend(&mut speed, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
}
