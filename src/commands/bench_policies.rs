//! `aeos bench policies`: closed-loop APE of each policy in each scene, lockstep, the same
//! trajectories and seeds for every policy; a markdown table of the means over the seeds.

use std::path::Path;
use std::process::ExitCode;

use aeos_controller::Policy;

use crate::commands::fly::report::FlightSummary;
use crate::onboard_config::OnboardConfig;

pub struct PoliciesRun<'a> {
    pub scenes: &'a [String],
    pub policies: &'a [String],
    pub sensor: &'a str,
    pub seconds: f64,
    pub seeds: &'a [u64],
    pub out: &'a Path,
}

/// APE and mean rotor speed of one scene and policy, summed over the seeds flown.
#[derive(Default, Clone, Copy)]
struct Cell {
    ape_sum: f64,
    speed_sum: f64,
    flights: u32,
    failed: u32,
}

pub fn run(config: &OnboardConfig, run: &PoliciesRun<'_>) -> anyhow::Result<ExitCode> {
    if run.seeds.is_empty() {
        anyhow::bail!("--seeds: give at least one seed");
    }
    let kinds = crate::commands::sim::scene_kinds(run.scenes)?;
    let policies: Vec<Policy> = run
        .policies
        .iter()
        .map(|p| p.parse().map_err(|e| anyhow::anyhow!("--policies: {e}")))
        .collect::<anyhow::Result<_>>()?;
    crate::out_dir::prepare(run.out, "--out")?;
    let flights = kinds.len() * policies.len() * run.seeds.len();
    let bar = indicatif::ProgressBar::new(flights as u64);
    let mut cells = vec![vec![Cell::default(); policies.len()]; kinds.len()];
    let mut summaries: Vec<(u64, FlightSummary)> = Vec::with_capacity(flights);
    // A (seed, scene) counts only when every policy flew it, so that every mean is over
    // the same flights; one that fails (a scene that cannot be built with this seed) is
    // reported and left out for all.
    let mut skipped: Vec<String> = Vec::new();
    for &seed in run.seeds {
        for (kind, row) in kinds.iter().zip(&mut cells) {
            let mut flown: Vec<FlightSummary> = Vec::with_capacity(policies.len());
            for policy in &policies {
                bar.set_message(format!("seed {seed} {} {policy}", kind.name()));
                let flight = crate::commands::sim::FlightArgs {
                    scene: Some(kind.name().to_string()),
                    map: None,
                    trajectory: None,
                    motion: None,
                    human_like: false,
                    sensor: Some(run.sensor.to_string()),
                    seed,
                };
                let dir = run
                    .out
                    .join(seed.to_string())
                    .join(kind.name())
                    .join(policy.to_string());
                match crate::commands::fly::fly_lockstep_summary(
                    config,
                    &flight,
                    *policy,
                    run.seconds,
                    &dir,
                ) {
                    Ok(summary) => flown.push(summary),
                    Err(e) => {
                        let reason = format!("seed {seed} {} {policy}: {e:#}", kind.name());
                        bar.suspend(|| tracing::warn!("left out of every policy's mean: {reason}"));
                        skipped.push(reason);
                        break;
                    }
                }
                bar.inc(1);
            }
            if flown.len() < policies.len() {
                bar.inc((policies.len() - flown.len()) as u64);
                continue;
            }
            for (summary, cell) in flown.into_iter().zip(row.iter_mut()) {
                cell.flights += 1;
                cell.speed_sum += summary.mean_rotor_speed_rad_s;
                match summary.ape_rmse_m {
                    Some(ape) => cell.ape_sum += ape,
                    None => cell.failed += 1,
                }
                summaries.push((seed, summary));
            }
        }
    }
    bar.finish_and_clear();
    print_table(run, &kinds, &policies, &cells);
    for reason in &skipped {
        println!("left out: {reason}");
    }
    let json: Vec<serde_json::Value> = summaries
        .iter()
        .map(|(seed, s)| serde_json::json!({ "seed": seed, "summary": s }))
        .chain(
            skipped
                .iter()
                .map(|reason| serde_json::json!({ "left_out": reason })),
        )
        .collect();
    std::fs::write(
        run.out.join("policies.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    Ok(ExitCode::SUCCESS)
}

fn print_table(
    run: &PoliciesRun<'_>,
    kinds: &[aeos_sim::scene::SceneKind],
    policies: &[Policy],
    cells: &[Vec<Cell>],
) {
    let seeds: Vec<String> = run.seeds.iter().map(u64::to_string).collect();
    println!(
        "{}: APE rmse (m) over {:.0} s, SE(3)-aligned, mean over seed(s) {} (mean rotor speed rad/s in brackets)\n",
        run.sensor,
        run.seconds,
        seeds.join(", ")
    );
    let header: Vec<String> = policies.iter().map(|p| p.to_string()).collect();
    println!("| scene | {} |", header.join(" | "));
    println!("|---|{}", "---:|".repeat(policies.len()));
    let mut scene_means = vec![0.0; policies.len()];
    for (kind, row) in kinds.iter().zip(cells) {
        let texts: Vec<String> = row
            .iter()
            .zip(&mut scene_means)
            .map(|(cell, sum)| {
                if cell.flights == 0 {
                    *sum = f64::NAN;
                    return "n/a".to_string();
                }
                let flown = cell.flights as f64;
                let speed = cell.speed_sum / flown;
                if cell.failed > 0 {
                    *sum = f64::NAN;
                    return format!("n/a in {} ({speed:.1})", cell.failed);
                }
                let ape = cell.ape_sum / flown;
                *sum += ape;
                format!("{ape:.3} ({speed:.1})")
            })
            .collect();
        println!("| {} | {} |", kind.name(), texts.join(" | "));
    }
    let means: Vec<String> = scene_means
        .iter()
        .map(|s| match s / kinds.len().max(1) as f64 {
            mean if mean.is_nan() => "n/a (a scene has no flight)".to_string(),
            mean => format!("**{mean:.3}**"),
        })
        .collect();
    println!("| mean | {} |", means.join(" | "));
}
