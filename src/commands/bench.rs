use std::process::{Command, ExitCode, Stdio};
use std::time::Duration;

use aeos_bench::transport::{run_hop_bench, run_hop_peer, HopBenchConfig};
use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// One publish -> receive hop of a full 24k-point LidarScan between two processes:
    /// iceoryx2 zero-copy with event wake-up vs a copying Unix socket, side by side.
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
            json,
        } => {
            if !(period_ms > 0.0 && period_ms.is_finite()) {
                anyhow::bail!("--period-ms must be positive, got {period_ms}");
            }
            let config = HopBenchConfig {
                messages,
                warmup,
                period: Duration::from_secs_f64(period_ms / 1e3),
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
            let report = run_hop_bench(&config, &spawn_peer)?;
            println!("{}", report.to_markdown());
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&report)?)?;
            }
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::SimScan { scans, seed } => {
            let rows = aeos_bench::sim_scan::run_scan_bench(scans.max(1), seed)?;
            println!("{}", aeos_bench::sim_scan::to_markdown(&rows));
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::TransportPeer { args } => {
            run_hop_peer(&args)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
