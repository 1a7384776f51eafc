use std::process::{Command, ExitCode, Stdio};
use std::time::Duration;

use aeos_bench::transport::{run_hop_bench, run_hop_peer, HopBenchConfig, WakeMode};
use clap::Subcommand;

use crate::supervisor::CpuWakeLatency;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// One publish -> receive hop of a full 24k-point LidarScan between two processes:
    /// iceoryx2 zero-copy vs a copying Unix socket, side by side, with the receiver woken by
    /// an event and/or polling (which keeps one core busy).
    Transport {
        /// Messages measured per transport.
        #[arg(long, default_value_t = 2000)]
        messages: usize,
        /// Messages sent first and not measured.
        #[arg(long, default_value_t = 100)]
        warmup: usize,
        /// Milliseconds between sends.
        #[arg(long, default_value_t = 2.0)]
        period_ms: f64,
        /// How the receiver learns of a message: sleeps until woken (event), spins on a
        /// non-blocking receive (poll), or both, one after the other.
        #[arg(long, default_value = "both", value_parser = ["event", "poll", "both"])]
        wake: String,
        /// Idle CPUs are held to at most this wake-up latency while the hops run, as the
        /// supervisor holds them for the pipeline (PM QoS); negative: idle states left alone.
        #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
        max_cpu_wake_latency_us: i64,
        /// Also write the report as JSON here.
        #[arg(long)]
        json: Option<std::path::PathBuf>,
    },
    /// Time to simulate one 20,000-point Mid-360 scan in each scene, one core and all cores.
    SimScan {
        /// Scans timed per scene and mode.
        #[arg(long, default_value_t = 50)]
        scans: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Fly the realism of these evaluation settings (for example config/eval.toml)
        /// instead of the ideal simulator.
        #[arg(long)]
        realism_from: Option<std::path::PathBuf>,
    },
    /// Odometry accuracy and speed: simulator, ingest and LIO in lockstep over every scene;
    /// APE (SE(3)-aligned) against the truth, drift in % of distance, and the time of each
    /// `process_scan` (wall and process CPU time, both of its rayon threads; the simulator runs
    /// between scans, not during).
    /// Ingest and the LIO over a flight log looped as a soak loops it, offline: the cost per
    /// scan of each pass for the aged estimator, against a fresh one flying the first pass
    /// after it (is a soak's slowdown the estimator's or the machine's?).
    LioSoak(crate::commands::bench_lio_soak::LioSoakArgs),
    LioAccuracy {
        /// Scenes to fly, comma-separated (default: all eight).
        #[arg(long, value_delimiter = ',')]
        scenes: Vec<String>,
        /// Seconds flown per scene.
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        /// Rotor speed, rad/s.
        #[arg(long, default_value_t = 8.0)]
        rotor_speed: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Closed-loop APE of scanning policies over the scenes: lockstep flights with the same
    /// trajectories and seeds, one per scene and policy; a markdown table and the mean.
    Policies {
        /// Scenes, comma-separated (default: all eight).
        #[arg(long, value_delimiter = ',')]
        scenes: Vec<String>,
        /// Policies, comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "fixed-slow,fixed-fast,random,mpc"
        )]
        policies: Vec<String>,
        /// mid360-tilted or narrow70.
        #[arg(long, default_value = "mid360-tilted")]
        sensor: String,
        /// Seconds flown per scene.
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        /// Seeds of the sensor noise, comma-separated: every policy flies every scene once
        /// per seed and the table shows the mean over the seeds.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        seeds: Vec<u64>,
        /// Each flight's log, trajectories and summary go to OUT/SEED/SCENE/POLICY/.
        #[arg(long, default_value = "out/policies")]
        out: std::path::PathBuf,
        /// Onboard configuration of the stages (default: config/onboard.toml if present).
        #[arg(long)]
        config: Option<std::path::PathBuf>,
    },
    /// Latency of every stage and end to end (scan -> motor command): the stages under the
    /// supervisor, a recorded flight replayed into them on its schedule; HdrHistogram
    /// percentiles corrected for coordinated omission, drops and late commands.
    Latency(crate::commands::bench_latency::LatencyArgs),
    /// The trained cost map on closed-loop observations: how far the compact int8 network
    /// and its MPC command are from the f32 reference, and the compact network plus the
    /// solve per control step (p50/p99).
    CostMap(crate::commands::bench_cost_map::CostMapArgs),
    /// The latency run pinned to cores with CPU and memory hogs on them, optionally on
    /// SCHED_FIFO; deadline misses are commands later than a scan period.
    Stress {
        #[command(flatten)]
        latency: crate::commands::bench_latency::LatencyArgs,
        #[command(flatten)]
        stress: crate::commands::stress::StressArgs,
    },
    /// The subscriber side of `transport` (started by it).
    #[command(hide = true)]
    TransportPeer {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

pub fn run(command: BenchCommand) -> anyhow::Result<ExitCode> {
    match command {
        BenchCommand::Transport {
            messages,
            warmup,
            period_ms,
            wake,
            max_cpu_wake_latency_us,
            json,
        } => {
            if !(period_ms > 0.0 && period_ms.is_finite()) {
                anyhow::bail!("--period-ms must be positive, got {period_ms}");
            }
            let config = HopBenchConfig {
                messages,
                warmup,
                period: Duration::from_secs_f64(period_ms / 1e3),
                wake: WakeMode::parse_selection(&wake)?,
                ..HopBenchConfig::default()
            };
            let exe = std::env::current_exe()?;
            let spawn_peer = |args: &[String]| {
                Command::new(&exe)
                    .arg("bench")
                    .arg("transport-peer")
                    .args(args)
                    .stdin(Stdio::null())
                    .spawn()
            };
            // The hop bench's peers run at normal priority, where pollers would delay them.
            let wake_latency = CpuWakeLatency::request(max_cpu_wake_latency_us, false);
            let report = run_hop_bench(&config, &spawn_peer)?;
            println!("{}", wake_latency.state().describe());
            println!("{}", report.to_markdown());
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&report)?)?;
            }
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::SimScan {
            scans,
            seed,
            realism_from,
        } => {
            let realism = match realism_from {
                Some(path) => crate::commands::eval::settings::EvalSettings::load(&path)?.realism,
                None => aeos_sim::Realism::default(),
            };
            let rows = aeos_bench::sim_scan::run_scan_bench(scans.max(1), seed, &realism)?;
            println!("{}", aeos_bench::sim_scan::to_markdown(&rows));
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::LioAccuracy {
            scenes,
            seconds,
            rotor_speed,
            seed,
        } => {
            let kinds = crate::commands::sim::scene_kinds(&scenes)?;
            println!("| scene | seconds | length m | scans | failed | alignment | APE rmse m | APE max m | rmse / length | points/scan | LIO ms p50 | p99 | max | LIO CPU ms p50 | p99 |");
            println!("|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
            for kind in kinds {
                let f = aeos_bench::lio_flight::fly_lockstep(kind, seconds, rotor_speed, seed)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", kind.name()))?;
                let (rmse, max) = f.ape.map_or((f64::NAN, f64::NAN), |a| (a.rmse, a.max));
                let times = aeos_bench::sim_scan::percentiles(f.scan_times_ms.clone());
                let cpu = aeos_bench::sim_scan::percentiles(f.scan_cpu_ms.clone());
                let points = f.scan_points.iter().sum::<usize>() / f.scan_points.len().max(1);
                println!(
                    "| {} | {seconds:.0} | {:.1} | {} | {} | {} | {rmse:.3} | {max:.3} | {:.2} % | {points} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
                    f.scene,
                    f.length_m,
                    f.estimate.len(),
                    f.failed_scans,
                    f.alignment,
                    100.0 * rmse / f.length_m.max(1e-9),
                    times.p50,
                    times.p99,
                    times.max,
                    cpu.p50,
                    cpu.p99
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Policies {
            scenes,
            policies,
            sensor,
            seconds,
            seeds,
            out,
            config,
        } => {
            let (config, _) =
                crate::onboard_config::OnboardConfig::load_or_default(config.as_deref())?;
            let run = crate::commands::bench_policies::PoliciesRun {
                scenes: &scenes,
                policies: &policies,
                sensor: &sensor,
                seconds,
                seeds: &seeds,
                out: &out,
            };
            crate::commands::bench_policies::run(&config, &run)
        }
        BenchCommand::LioSoak(args) => crate::commands::bench_lio_soak::run(args),
        BenchCommand::Latency(args) => crate::commands::bench_latency::run(args),
        BenchCommand::CostMap(args) => crate::commands::bench_cost_map::run(args),
        BenchCommand::Stress { latency, stress } => {
            crate::commands::bench_latency::run_with_stress(latency, Some(stress))
        }
        BenchCommand::TransportPeer { args } => {
            run_hop_peer(&args)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
