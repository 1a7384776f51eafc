//! `learning_curve.png`: six panels against environment steps, from `train.csv` and
//! `heldout.csv`: the reward per step and its two terms, the held-out APE, the policy's
//! mean |action| and sigma, its entropy, the critic's loss, and the update's approximate KL. Each update's value is drawn faint, and over it
//! the mean of the last [`SMOOTHING`] updates: the updates take the scenes in turn, so the
//! raw values jump with the scene.

use std::path::Path;

use anyhow::Context;
use plotters::prelude::*;

use crate::plots::{axis, draw_png, ticks, titled};

/// Updates in the trailing mean: a multiple of the usual cycles through the scenes (1, 2,
/// 3, 4 or 6 updates).
const SMOOTHING: usize = 12;

/// Columns of `train.csv` by name, as f64 (empty cells are NaN).
fn columns(path: &Path, names: &[&str]) -> anyhow::Result<Vec<Vec<f64>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let indices: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .with_context(|| format!("{}: no column {n}", path.display()))
        })
        .collect::<anyhow::Result<_>>()?;
    let mut out = vec![Vec::new(); names.len()];
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        for (column, &i) in out.iter_mut().zip(&indices) {
            column.push(
                cells
                    .get(i)
                    .and_then(|c| c.parse().ok())
                    .unwrap_or(f64::NAN),
            );
        }
    }
    Ok(out)
}

struct Series {
    points: Vec<(f64, f64)>,
    name: &'static str,
    colour: RGBColor,
    /// Faint per update with a bold trailing mean; else bold with a dot at each point.
    per_update: bool,
}

pub fn draw(csv: &Path, heldout_csv: &Path, png: &Path) -> anyhow::Result<()> {
    let names = [
        "env_steps",
        "mean_reward",
        "mean_exploration",
        "mean_odometry",
        "mean_abs_action",
        "sigma",
        "value_loss",
        "approx_kl",
        "entropy",
    ];
    let c = columns(csv, &names)?;
    anyhow::ensure!(!c[0].is_empty(), "{}: no updates yet", csv.display());
    let steps_max = c[0].iter().copied().fold(1.0, f64::max);
    let column = |k: usize, name: &'static str, colour: RGBColor| Series {
        points: c[0]
            .iter()
            .zip(&c[k])
            .filter(|(_, v)| v.is_finite())
            .map(|(&s, &v)| (s, v))
            .collect(),
        name,
        colour,
        per_update: true,
    };
    let heldout = super::heldout::mean_ape_by_update(heldout_csv)?;
    let panels: Vec<(&str, Vec<Series>)> = vec![
        (
            "reward per step",
            vec![
                column(1, "total", RGBColor(20, 20, 20)),
                column(2, "exploration", RGBColor(31, 119, 180)),
                column(3, "odometry", RGBColor(214, 39, 40)),
            ],
        ),
        (
            "held-out APE [m]",
            vec![Series {
                points: heldout,
                name: "mean over the scenes",
                colour: RGBColor(140, 86, 75),
                per_update: false,
            }],
        ),
        (
            "rotor command [rad/s]",
            vec![
                column(4, "mean |action|", RGBColor(23, 190, 207)),
                column(5, "sigma", RGBColor(44, 160, 44)),
            ],
        ),
        (
            "policy entropy [nats]",
            vec![column(8, "entropy", RGBColor(227, 119, 194))],
        ),
        (
            "critic loss",
            vec![column(6, "value loss", RGBColor(148, 103, 189))],
        ),
        (
            "approximate KL",
            vec![column(7, "KL", RGBColor(255, 127, 14))],
        ),
    ];
    draw_png(png, (1400, 1250), |root| {
        let rest = titled(
            root,
            "Training of the cost map (PPO through the MPC)",
            &format!(
                "faint: each update; bold: mean of the last {SMOOTHING} updates; held-out APE: the policy's mean flown every few updates; against environment steps (0.1 s control periods)"
            ),
        )?;
        let areas = rest.split_evenly((3, 2));
        for (area, (label, series)) in areas.iter().zip(panels) {
            let values = series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .filter(|v| v.is_finite());
            let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
            let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
            let pad = ((hi - lo) * 0.1).max(1e-6);
            let mut chart = ChartBuilder::on(area)
                .margin(16)
                .x_label_area_size(44)
                .y_label_area_size(90)
                .build_cartesian_2d(0.0..steps_max, (lo - pad)..(hi + pad))?;
            chart
                .configure_mesh()
                .x_label_formatter(&|v| format!("{}k", (v / 1000.0).round()))
                .x_desc("environment steps")
                .y_desc(label)
                .label_style(ticks())
                .axis_desc_style(axis())
                .draw()?;
            for s in series {
                let colour = s.colour;
                let bold = if s.per_update {
                    chart.draw_series(LineSeries::new(
                        s.points.iter().copied(),
                        colour.mix(0.3).stroke_width(1),
                    ))?;
                    chart.draw_series(LineSeries::new(
                        trailing_mean(&s.points),
                        colour.stroke_width(3),
                    ))?
                } else {
                    chart.draw_series(
                        s.points.iter().map(|&p| Circle::new(p, 4, colour.filled())),
                    )?;
                    chart.draw_series(LineSeries::new(
                        s.points.iter().copied(),
                        colour.stroke_width(3),
                    ))?
                };
                bold.label(s.name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3))
                });
            }
            chart
                .configure_series_labels()
                .label_font(ticks())
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
        Ok(())
    })
}

/// Each point's value replaced by the mean of it and the [`SMOOTHING`] - 1 before it.
fn trailing_mean(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    points
        .iter()
        .enumerate()
        .map(|(i, &(x, _))| {
            let window = &points[(i + 1).saturating_sub(SMOOTHING)..=i];
            let mean = window.iter().map(|&(_, v)| v).sum::<f64>() / window.len() as f64;
            (x, mean)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_trailing_mean_flattens_a_cycle_through_the_scenes() {
        let cycle = [0.3, 0.45, 0.4];
        let points: Vec<(f64, f64)> = (0..36).map(|i| (i as f64, cycle[i % 3])).collect();
        let smooth = trailing_mean(&points);
        assert_eq!(smooth[0], (0.0, 0.3));
        for &(_, v) in &smooth[SMOOTHING - 1..] {
            assert!((v - 0.38333333333333336).abs() < 1e-12, "{v}");
        }
    }
}
