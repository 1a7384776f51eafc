//! `aeos fly`: a closed-loop flight with a scanning policy, through the process pipeline
//! (default) or the same cores in lockstep; then its APE, latency and pictures.

mod lockstep;
pub mod plots;
pub mod processes;
pub mod report;

use std::path::PathBuf;
use std::process::ExitCode;

use aeos_pipeline::{ActiveChainConfig, ClosedLoopConfig, Start};
use aeos_sim::SimConfig;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use crate::commands::sim::FlightArgs;
use crate::onboard_config::OnboardConfig;

#[derive(Debug, Args)]
pub struct FlyArgs {
    #[command(flatten)]
    pub flight: FlightArgs,
    /// fixed-slow, fixed-fast, random, mpc, nn-only or aeos (the last two fly the shipped
    /// weights in models/, or [controller] weights; without any they fly the fallback).
    #[arg(long, default_value = "mpc")]
    pub policy: String,
    /// Seconds to fly.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// Run the simulator and every stage in this one process, deterministically, instead of
    /// as supervised processes at 1x real time.
    #[arg(long)]
    pub lockstep: bool,
    /// Where flight.mcap, the TUM trajectories, summary.json and the pictures go.
    #[arg(long, default_value = "out/fly")]
    pub out: PathBuf,
    /// Onboard configuration to start from (default: config/onboard.toml if present).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Rotor speed before the controller's first command, rad/s.
    #[arg(long, default_value_t = 8.0)]
    pub initial_rotor_speed: f64,
}

pub fn run(args: FlyArgs) -> anyhow::Result<ExitCode> {
    if !(args.duration > 0.0 && args.duration.is_finite()) {
        anyhow::bail!(
            "--duration must be a positive number of seconds, got {}",
            args.duration
        );
    }
    let policy: aeos_controller::Policy = args
        .policy
        .parse()
        .map_err(|e| anyhow::anyhow!("--policy: {e}"))?;
    let scene_name = args.flight.plan().scene_name();
    crate::out_dir::prepare(&args.out, "--out")?;
    let log = args.out.join("flight.mcap");
    let (config, config_path) = OnboardConfig::load_or_default(args.config.as_deref())?;
    let sensor = args.flight.sensor_model(&config.sensor)?;
    let scans = (args.duration * 10.0).round() as u64;
    let bar = ProgressBar::new(scans);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:30}] {pos}/{len} scans ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let mode = if args.lockstep {
        "lockstep"
    } else {
        "processes"
    };
    bar.set_message(format!("{scene_name} {policy} {}", mode));
    let faults = if args.lockstep {
        let ignored = config.set_but_ignored_by_lockstep();
        if !ignored.is_empty() {
            tracing::warn!(
                "--lockstep does not read {} of {}: those settings have no effect on this flight",
                ignored.join(", "),
                config_path
                    .as_ref()
                    .map_or("the configuration".to_string(), |p| p.display().to_string())
            );
        }
        let setup = lockstep_setup(
            &config,
            &args.flight,
            policy,
            args.duration,
            args.initial_rotor_speed,
        )?;
        lockstep::fly(setup, &log, &bar)?;
        Vec::new()
    } else {
        let base: toml::Table = match &config_path {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read {}", path.display()))?;
                toml::from_str(&text).with_context(|| format!("invalid {}", path.display()))?
            }
            None => toml::Table::new(),
        };
        let setup = processes::ProcessFlight {
            base,
            scene: &scene_name,
            sensor: args.flight.sensor.as_deref(),
            policy: &args.policy,
            seed: args.flight.seed,
            duration_s: args.duration,
            initial_rotor_speed: args.initial_rotor_speed,
            map: args.flight.map.clone(),
            trajectory: args.flight.trajectory.clone(),
            motion: args.flight.motion.clone(),
            human_like: args.flight.human_like,
        };
        processes::fly(setup, &args.out, &log, &bar)?
    };
    bar.finish_and_clear();

    let labels = report::Labels {
        policy: &args.policy,
        scene: &scene_name,
        sensor: &sensor.name,
        mode,
    };
    let (mut summary, series) = report::analyse(&log, &args.out, labels)?;
    summary.faults = faults.iter().map(ToString::to_string).collect();
    let summary_path = args.out.join("summary.json");
    std::fs::write(&summary_path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("cannot write {}", summary_path.display()))?;
    for (name, result) in [
        (
            "trajectory.png",
            plots::trajectory(&series, &summary, &args.out.join("trajectory.png")),
        ),
        (
            "rotor.png",
            plots::rotor(&series, &summary, &args.out.join("rotor.png")),
        ),
        (
            "panorama.png",
            plots::panorama(&log, &series, &summary, &args.out.join("panorama.png")),
        ),
    ] {
        if let Err(e) = result {
            tracing::warn!("{name} not drawn: {e:#}");
        }
    }
    print_summary(&summary, &args.out);
    if summary.faults.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        Ok(ExitCode::from(crate::supervisor::EXIT_FAULTED))
    }
}

/// A lockstep flight's settings from the onboard configuration and the flight's choices.
fn lockstep_setup<'a>(
    config: &OnboardConfig,
    flight: &'a FlightArgs,
    policy: aeos_controller::Policy,
    duration_s: f64,
    initial_rotor_speed: f64,
) -> anyhow::Result<lockstep::LockstepFlight<'a>> {
    let sensor = flight.sensor_model(&config.sensor)?;
    let mut closed_loop = closed_loop_config(config, sensor, policy, initial_rotor_speed)?;
    closed_loop.sim.seed = flight.seed;
    closed_loop.sim.parallel = true;
    Ok(lockstep::LockstepFlight {
        flight,
        config: closed_loop,
        duration_s,
    })
}

/// The closed loop of the onboard configuration with `sensor` and `policy`, from rest, with
/// the simulator's defaults (noise seed 1, one thread, the ideal hardware).
pub fn closed_loop_config(
    config: &OnboardConfig,
    sensor: aeos_types::SensorModel,
    policy: aeos_controller::Policy,
    initial_rotor_speed: f64,
) -> anyhow::Result<ClosedLoopConfig> {
    let mut controller = config.controller.clone();
    controller.policy = policy;
    Ok(ClosedLoopConfig {
        lio: config.lio.to_config(&sensor)?,
        ingest: config.ingest.clone(),
        active: Some(ActiveChainConfig {
            panorama: config.panorama.clone(),
            uncertainty: config.uncertainty,
            fov: aeos_uncertainty::SensorFov::of(&sensor),
            controller,
            skip_unread_stages: false,
        }),
        sim: SimConfig {
            sensor,
            initial_rotor_speed,
            ..SimConfig::default()
        },
        start: Start::AtRest,
    })
}

/// One lockstep flight into `out` with the given onboard configuration, for comparisons of
/// policies: its summary (the log is removed, the TUM trajectories and summary.json kept).
pub fn fly_lockstep_summary(
    config: &OnboardConfig,
    flight: &FlightArgs,
    policy: aeos_controller::Policy,
    duration_s: f64,
    out: &std::path::Path,
) -> anyhow::Result<report::FlightSummary> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let setup = lockstep_setup(config, flight, policy, duration_s, 8.0)?;
    let sensor = setup.config.sim.sensor.name.clone();
    let log = out.join("flight.mcap");
    lockstep::fly(setup, &log, &ProgressBar::hidden())?;
    let name = flight.plan().scene_name();
    let labels = report::Labels {
        policy: &policy.to_string(),
        scene: &name,
        sensor: &sensor,
        mode: "lockstep",
    };
    let (summary, _) = report::analyse(&log, out, labels)?;
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    // A minute's log with the registered scans is hundreds of MB; the trajectories stay.
    std::fs::remove_file(&log).with_context(|| format!("cannot remove {}", log.display()))?;
    Ok(summary)
}

fn print_summary(summary: &report::FlightSummary, out: &std::path::Path) {
    let metres = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.3} m"));
    println!(
        "{} through {} ({}, {}): {:.0} m in {:.1} s, {} scans, {} odometry, {} commands, {} dropped",
        summary.policy,
        summary.scene,
        summary.sensor,
        summary.mode,
        summary.length_m,
        summary.duration_s,
        summary.scans,
        summary.odometry,
        summary.commands,
        summary.dropped
    );
    println!(
        "APE ({}): rmse {}, max {}; mean rotor speed {:.2} rad/s",
        summary.ape_alignment,
        metres(summary.ape_rmse_m),
        metres(summary.ape_max_m),
        summary.mean_rotor_speed_rad_s
    );
    println!("latency (us)        n      p50      p90      p99      max");
    for (stage, l) in &summary.latency_us {
        println!(
            "  {stage:<15} {:>6} {:>8} {:>8} {:>8} {:>8}",
            l.n, l.p50, l.p90, l.p99, l.max
        );
    }
    if !summary.faults.is_empty() {
        println!(
            "FAULTED: {} stage exit(s) not asked for; the figures above are of a faulted flight:",
            summary.faults.len()
        );
        for fault in &summary.faults {
            println!("  {fault}");
        }
    }
    println!("wrote {}/{{flight.mcap, estimate.tum, groundtruth.tum, summary.json, trajectory.png, rotor.png, panorama.png}}", out.display());
}
