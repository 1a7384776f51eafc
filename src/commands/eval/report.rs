//! What an evaluation writes: `eval.md` and `eval.json` over every flight of the
//! selection, each flight's trajectory picture, and per scene the rotor under each policy.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

use anyhow::Context;

use super::flight::FlightTrack;
use super::jobs::{CachedFlight, Job, Selection};
use super::rotor_figure;
use super::settings::EvalSettings;
use super::tables::{self, METRICS};
use crate::commands::fly::report::{FlightSeries, FlightSummary};
use crate::commands::latency_stats::LatencyUs;

pub struct RunContext<'a> {
    pub settings: &'a EvalSettings,
    pub selection: &'a Selection,
    pub settings_path: &'a Path,
    /// Per-stage cost of the flights flown in this run, microseconds.
    pub timing: BTreeMap<String, LatencyUs>,
    pub flown_seconds: f64,
    pub wall_s: f64,
    pub workers: usize,
    pub quick: bool,
}

pub fn write(out: &Path, flights: &[CachedFlight], context: &RunContext<'_>) -> anyhow::Result<()> {
    let md = markdown(flights, context);
    let md_path = out.join("eval.md");
    std::fs::write(&md_path, md).with_context(|| format!("cannot write {}", md_path.display()))?;
    let json = serde_json::json!({
        "settings": context.settings,
        "quick": context.quick,
        "flights": flights,
        "timing_us": context.timing,
        "flown_seconds": context.flown_seconds,
        "wall_s": context.wall_s,
        "workers": context.workers,
    });
    let json_path = out.join("eval.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("cannot write {}", json_path.display()))?;
    Ok(())
}

fn markdown(flights: &[CachedFlight], context: &RunContext<'_>) -> String {
    let s = context.selection;
    let p = &context.settings.protocol;
    let seeds: Vec<String> = s.seeds.iter().map(u64::to_string).collect();
    let mut md = String::new();
    let _ = writeln!(md, "# Evaluation\n");
    let _ = writeln!(
        md,
        "Settings: `{}`; scene seed {}; noise seeds {}; training part the first {:.0} % of each trajectory by length; motion: {}.{}\n",
        context.settings_path.display(),
        p.scene_seed,
        seeds.join(", "),
        p.train_fraction * 100.0,
        p.motion_description(),
        if context.quick {
            " **Quick run: the first 20 s of each part only.**"
        } else {
            ""
        }
    );
    let _ = writeln!(
        md,
        "Cells: mean ± sample standard deviation over the noise seeds; best of a row in bold; \
         `(k/n div.)`: k of the n flights diverged (the estimate aligned at its first pose \
         further from the truth than {} m + {:.0} % of the distance flown); diverged flights \
         stay in the means. nn-only and aeos stay empty until trained weights exist.\n",
        context.settings.divergence.error_m,
        context.settings.divergence.error_fraction * 100.0
    );
    let generated: Vec<String> = s
        .scenes
        .iter()
        .filter(|k| !k.is_map())
        .map(|k| k.name())
        .collect();
    let maps: Vec<String> = s
        .scenes
        .iter()
        .filter(|k| k.is_map())
        .map(|k| k.name())
        .collect();
    for (group, scenes) in [("", &generated), (", real maps", &maps)] {
        for sensor in &s.sensors {
            for &part in &s.parts {
                let mine: Vec<&CachedFlight> = flights
                    .iter()
                    .filter(|f| &f.sensor == sensor && f.part == part && scenes.contains(&f.scene))
                    .collect();
                if mine.is_empty() {
                    continue;
                }
                let _ = writeln!(md, "## {sensor}{group}, {}\n", tables::part_title(part));
                section(&mut md, &mine, scenes, &s.seeds);
            }
        }
    }
    if !context.timing.is_empty() {
        let _ = writeln!(
            md,
            "## Throughput\n\n{:.0} flight-seconds flown in {:.0} s on {} worker(s): {:.1}x real time. \
             Per scan (one control period), over the flights flown in this run, microseconds \
             (stages measured from the stage before; `sim` is the simulator's period; \
             `control_period` is the simulator and every stage):\n",
            context.flown_seconds,
            context.wall_s,
            context.workers,
            context.flown_seconds / context.wall_s.max(1e-9)
        );
        let _ = writeln!(
            md,
            "| stage | n | p50 | p90 | p99 | max |\n|---|---:|---:|---:|---:|---:|"
        );
        for (stage, l) in &context.timing {
            let _ = writeln!(
                md,
                "| {stage} | {} | {} | {} | {} | {} |",
                l.n, l.p50, l.p90, l.p99, l.max
            );
        }
        md.push('\n');
    }
    md
}

/// The tables of one sensor and part over `scenes`.
fn section(md: &mut String, flights: &[&CachedFlight], scenes: &[String], seeds: &[u64]) {
    for metric in &METRICS {
        let _ = writeln!(md, "### {} ({})\n", metric.title, metric.unit);
        tables::table(md, flights, scenes, metric);
        md.push('\n');
    }
    let _ = writeln!(md, "### Diverged flights\n");
    tables::diverged(md, flights, scenes);
    md.push('\n');
    let (separated, compared, lines) = tables::discrimination(flights, scenes);
    let _ = writeln!(
        md,
        "### Discrimination\n\nScenes where the best and worst policy differ by more than twice the larger seed spread (SE(3) APE; only scenes with two or more seeds in every cell count): **{separated} of {compared}**.\n\n{lines}"
    );
    let _ = writeln!(md, "### Per seed (SE(3) APE, m)\n");
    tables::per_seed(md, flights, scenes, seeds);
    md.push('\n');
}

/// `trajectory.png` of one flight, with the fly command's picture.
pub fn trajectory_plot(
    job: &Job,
    entry: &CachedFlight,
    track: &FlightTrack,
    path: &Path,
) -> anyhow::Result<()> {
    let series = FlightSeries {
        truth: track.truth.clone(),
        estimate: track.estimate.clone(),
        errors: track.errors.clone(),
        rotor: track.rotor.clone(),
        commands: track.commands.clone(),
        last_profile: None,
    };
    let m = &entry.metrics;
    let summary = FlightSummary {
        policy: job.policy.to_string(),
        scene: job.scene.name().to_string(),
        sensor: job.sensor.clone(),
        mode: format!("eval {} seed {}", job.part.name(), job.noise_seed),
        ape_rmse_m: m.ape_se3_m,
        ape_mean_m: None,
        ape_max_m: track.errors.iter().map(|e| e.2).reduce(f64::max),
        ape_alignment: "se3".to_string(),
        length_m: m.length_m,
        duration_s: m.duration_s,
        scans: m.scans,
        odometry: track.estimate.len() as u64,
        commands: track.commands.len() as u64,
        dropped: 0,
        mean_rotor_speed_rad_s: m.mean_abs_rotor_speed_rad_s,
        latency_us: BTreeMap::new(),
        faults: Vec::new(),
    };
    crate::commands::fly::plots::trajectory(&series, &summary, path)
}

/// Per (sensor, part, scene, seed): `rotor-<scene>-seed<k>.png` beside the flights, from
/// the `rotor.csv` of each policy flown. Missing series are skipped with a warning.
pub fn rotor_figures(out: &Path, all: &[Job]) {
    let mut groups: BTreeMap<(String, &'static str, String, u64), Vec<&Job>> = BTreeMap::new();
    for job in all {
        groups
            .entry((
                job.sensor.clone(),
                job.part.name(),
                job.scene.name(),
                job.noise_seed,
            ))
            .or_default()
            .push(job);
    }
    for ((sensor, part, scene, seed), jobs) in groups {
        let series: Vec<(String, rotor_figure::RotorSeries)> = jobs
            .iter()
            .filter_map(|job| {
                let path = job.dir(out).join("rotor.csv");
                if !path.exists() {
                    return None;
                }
                match rotor_figure::read_csv(&path) {
                    Ok(s) => Some((job.policy.to_string(), s)),
                    Err(e) => {
                        tracing::warn!("rotor figure: {e:#}");
                        None
                    }
                }
            })
            .collect();
        if series.is_empty() {
            continue;
        }
        let dir = out.join("flights").join(&sensor).join(part).join(&scene);
        let path = dir.join(format!("rotor-seed{seed}.png"));
        let title = format!("Rotor by policy: {scene}, sensor {sensor}, {part}, noise seed {seed}");
        if let Err(e) = rotor_figure::draw(&title, &series, &path) {
            tracing::warn!("{}: not drawn: {e:#}", path.display());
        }
    }
}
