//! `eval.md`: the paper's layout (scene rows, policy columns, a mean row, best in bold)
//! with the spread over noise seeds, one table per sensor, part and metric, a per-seed
//! table, and the count of scenes the benchmark separates.

use std::fmt::Write;

use super::flight::Part;
use super::jobs::CachedFlight;

/// The policies' columns, in the paper's order; those not flown stay visible and empty.
pub const COLUMNS: [&str; 6] = [
    "fixed-slow",
    "fixed-fast",
    "random",
    "mpc",
    "nn-only",
    "aeos",
];

/// A metric of the tables: its title and how to read it from a flight.
pub struct Metric {
    pub title: &'static str,
    pub unit: &'static str,
    /// Which way is best, for the bold; `None` for a description that is not a score.
    pub lower_is_better: Option<bool>,
    pub value: fn(&CachedFlight) -> Option<f64>,
}

pub const METRICS: [Metric; 6] = [
    Metric {
        title: "APE rmse, SE(3)-aligned",
        unit: "m",
        lower_is_better: Some(true),
        value: |f| f.metrics.ape_se3_m,
    },
    Metric {
        title: "APE rmse, aligned at the first pose",
        unit: "m",
        lower_is_better: Some(true),
        value: |f| f.metrics.ape_origin_m,
    },
    Metric {
        title: "RTE rmse over 2 s",
        unit: "m",
        lower_is_better: Some(true),
        value: |f| f.metrics.rte_2s_m,
    },
    Metric {
        title: "RTE rmse over 10 m",
        unit: "m",
        lower_is_better: Some(true),
        value: |f| f.metrics.rte_10m_m,
    },
    Metric {
        title: "Drift (mean RTE over 10 m)",
        unit: "%",
        lower_is_better: Some(true),
        value: |f| f.metrics.drift_pct,
    },
    Metric {
        title: "Mean rotor speed |omega|",
        unit: "rad/s",
        lower_is_better: None,
        value: |f| Some(f.metrics.mean_abs_rotor_speed_rad_s),
    },
];

/// Mean and sample standard deviation (0 for one value).
pub fn mean_sd(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let sd = if values.len() > 1 {
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Some((mean, sd))
}

/// One cell: the values over the seeds and the diverged flights among them.
struct Cell {
    values: Vec<f64>,
    diverged: usize,
    flights: usize,
}

fn cell(flights: &[&CachedFlight], scene: &str, policy: &str, metric: &Metric) -> Cell {
    let mine: Vec<&&CachedFlight> = flights
        .iter()
        .filter(|f| f.scene == scene && f.policy == policy)
        .collect();
    Cell {
        values: mine.iter().filter_map(|f| (metric.value)(f)).collect(),
        diverged: mine.iter().filter(|f| f.metrics.diverged).count(),
        flights: mine.len(),
    }
}

fn format_value(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else if v.abs() >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// The table of `metric` for one sensor and part: scene rows, policy columns, a mean row.
pub fn table(out: &mut String, flights: &[&CachedFlight], scenes: &[String], metric: &Metric) {
    let _ = writeln!(out, "| scene | {} |", COLUMNS.join(" | "));
    let _ = writeln!(out, "|---|{}", "---:|".repeat(COLUMNS.len()));
    let mut column_means: Vec<Vec<f64>> = vec![Vec::new(); COLUMNS.len()];
    let mut complete = vec![true; COLUMNS.len()];
    for scene in scenes {
        let cells: Vec<Cell> = COLUMNS
            .iter()
            .map(|p| cell(flights, scene, p, metric))
            .collect();
        let means: Vec<Option<(f64, f64)>> = cells.iter().map(|c| mean_sd(&c.values)).collect();
        let best = best_of(&means, metric.lower_is_better);
        let texts: Vec<String> = cells
            .iter()
            .zip(&means)
            .enumerate()
            .map(|(k, (c, m))| {
                match m {
                    Some((mean, _)) => column_means[k].push(*mean),
                    None => complete[k] = false,
                }
                render(c, *m, best == Some(k))
            })
            .collect();
        let _ = writeln!(out, "| {scene} | {} |", texts.join(" | "));
    }
    let means: Vec<Option<(f64, f64)>> = column_means
        .iter()
        .zip(&complete)
        .map(|(v, &all)| {
            if all {
                mean_sd(v).map(|(m, _)| (m, 0.0))
            } else {
                None
            }
        })
        .collect();
    let best = best_of(&means, metric.lower_is_better);
    let texts: Vec<String> = means
        .iter()
        .enumerate()
        .map(|(k, m)| match m {
            Some((mean, _)) if best == Some(k) => format!("**{}**", format_value(*mean)),
            Some((mean, _)) => format_value(*mean),
            None => String::new(),
        })
        .collect();
    let _ = writeln!(out, "| **mean** | {} |", texts.join(" | "));
}

fn best_of(means: &[Option<(f64, f64)>], lower_is_better: Option<bool>) -> Option<usize> {
    let lower_is_better = lower_is_better?;
    let flown: Vec<(usize, f64)> = means
        .iter()
        .enumerate()
        .filter_map(|(k, m)| m.map(|(v, _)| (k, v)))
        .collect();
    if flown.len() < 2 {
        return None;
    }
    let pick = if lower_is_better {
        flown.iter().min_by(|a, b| a.1.total_cmp(&b.1))
    } else {
        flown.iter().max_by(|a, b| a.1.total_cmp(&b.1))
    };
    pick.map(|p| p.0)
}

fn render(c: &Cell, m: Option<(f64, f64)>, best: bool) -> String {
    let Some((mean, sd)) = m else {
        return String::new();
    };
    let mut text = format_value(mean);
    if best {
        text = format!("**{text}**");
    }
    if c.values.len() > 1 {
        text = format!("{text} ± {}", format_value(sd));
    }
    if c.diverged > 0 {
        text = format!("{text} ({}/{} div.)", c.diverged, c.flights);
    }
    text
}

/// Per scene: whether the best and worst flown policy differ by more than twice the larger
/// of their seed spreads (SE(3) APE). Returns (separated scenes, scenes with two or more
/// policies flown).
pub fn discrimination(flights: &[&CachedFlight], scenes: &[String]) -> (usize, usize, String) {
    let metric = &METRICS[0];
    let mut separated = 0;
    let mut compared = 0;
    let mut lines = String::new();
    for scene in scenes {
        let means: Vec<(&str, f64, f64)> = COLUMNS
            .iter()
            .filter_map(|p| {
                mean_sd(&cell(flights, scene, p, metric).values).map(|(m, s)| (*p, m, s))
            })
            .collect();
        // A spread needs two seeds in every cell compared.
        if means.len() < 2
            || COLUMNS.iter().any(|p| {
                let n = cell(flights, scene, p, metric).values.len();
                n == 1
            })
        {
            continue;
        }
        compared += 1;
        let best = means.iter().min_by(|a, b| a.1.total_cmp(&b.1));
        let worst = means.iter().max_by(|a, b| a.1.total_cmp(&b.1));
        if let (Some(b), Some(w)) = (best, worst) {
            let spread = b.2.max(w.2);
            let yes = w.1 - b.1 > 2.0 * spread;
            separated += usize::from(yes);
            let _ = writeln!(
                lines,
                "- {scene}: best {} {}, worst {} {} (x{:.1}); larger seed spread {}: {}",
                b.0,
                format_value(b.1),
                w.0,
                format_value(w.1),
                w.1 / b.1.max(1e-9),
                format_value(spread),
                if yes { "separated" } else { "not separated" }
            );
        }
    }
    (separated, compared, lines)
}

/// Diverged flights of every scene and policy, `k/n`, and their totals.
pub fn diverged(out: &mut String, flights: &[&CachedFlight], scenes: &[String]) {
    let _ = writeln!(out, "| scene | {} |", COLUMNS.join(" | "));
    let _ = writeln!(out, "|---|{}", "---:|".repeat(COLUMNS.len()));
    let count = |scene: Option<&str>, policy: &str| {
        let mine: Vec<&&CachedFlight> = flights
            .iter()
            .filter(|f| f.policy == policy && scene.is_none_or(|s| f.scene == s))
            .filter(|f| scenes.contains(&f.scene))
            .collect();
        if mine.is_empty() {
            return String::new();
        }
        let k = mine.iter().filter(|f| f.metrics.diverged).count();
        format!("{k}/{}", mine.len())
    };
    for scene in scenes {
        let texts: Vec<String> = COLUMNS.iter().map(|p| count(Some(scene), p)).collect();
        let _ = writeln!(out, "| {scene} | {} |", texts.join(" | "));
    }
    let texts: Vec<String> = COLUMNS.iter().map(|p| count(None, p)).collect();
    let _ = writeln!(out, "| **all** | {} |", texts.join(" | "));
}

/// The per-seed table of SE(3) APE: one row per scene and seed.
pub fn per_seed(out: &mut String, flights: &[&CachedFlight], scenes: &[String], seeds: &[u64]) {
    let _ = writeln!(out, "| scene | seed | {} |", COLUMNS.join(" | "));
    let _ = writeln!(out, "|---|---:|{}", "---:|".repeat(COLUMNS.len()));
    for scene in scenes {
        for seed in seeds {
            let texts: Vec<String> = COLUMNS
                .iter()
                .map(|p| {
                    flights
                        .iter()
                        .find(|f| f.scene == *scene && f.policy == *p && f.noise_seed == *seed)
                        .map(|f| {
                            let v = f.metrics.ape_se3_m.map_or("n/a".into(), format_value);
                            if f.metrics.diverged {
                                format!("{v} (div.)")
                            } else {
                                v
                            }
                        })
                        .unwrap_or_default()
                })
                .collect();
            let _ = writeln!(out, "| {scene} | {seed} | {} |", texts.join(" | "));
        }
    }
}

pub fn part_title(part: Part) -> &'static str {
    match part {
        Part::Full => "whole flight, from rest",
        Part::HeldOut => "held-out part (the last 60 %), from the true state at its start",
    }
}
