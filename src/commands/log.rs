use std::path::PathBuf;
use std::process::ExitCode;

use aeos_replay::synthetic::{write_synthetic_log, SyntheticFlight};
use aeos_replay::FlightLog;
use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum LogCommand {
    /// Topics, message counts and time span of a flight log; problems found in it.
    Info { file: PathBuf },
    /// Write a synthetic sensor log (LiDAR on a rotor in a box room, IMU, encoder).
    Synthetic {
        #[arg(long)]
        out: PathBuf,
        /// Seconds of data.
        #[arg(long, default_value_t = 2.0)]
        duration: f64,
        /// Rotor speed in rad/s.
        #[arg(long, default_value_t = 8.0)]
        rotor_rate: f64,
    },
}

pub fn run(command: LogCommand) -> anyhow::Result<ExitCode> {
    match command {
        LogCommand::Info { file } => {
            let log = FlightLog::open(&file)?;
            let summary = log.summary();
            println!(
                "{:<22} {:>9} {:>12} {:>9}",
                "topic", "messages", "start (s)", "span (s)"
            );
            for (topic, t) in &summary.topics {
                println!(
                    "{topic:<22} {:>9} {:>12.3} {:>9.3}",
                    t.messages,
                    t.first_ns as f64 / 1e9,
                    (t.last_ns - t.first_ns) as f64 / 1e9
                );
            }
            super::print_errors(&summary.errors);
            Ok(if summary.errors.is_empty() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            })
        }
        LogCommand::Synthetic {
            out,
            duration,
            rotor_rate,
        } => {
            if !(duration > 0.0 && duration.is_finite() && rotor_rate.is_finite()) {
                anyhow::bail!("--duration must be positive and --rotor-rate finite");
            }
            let flight = SyntheticFlight {
                duration_s: duration,
                rotor_rate,
                ..SyntheticFlight::default()
            };
            let counts = write_synthetic_log(&out, &flight)?;
            println!(
                "wrote {}: {} packets ({} points), {} IMU, {} encoder samples over {duration} s",
                out.display(),
                counts.packets,
                counts.points,
                counts.imu,
                counts.encoder
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}
