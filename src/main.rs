//! `aeos`: the one binary of AEOS onboard.

// The CLI prints its results (the libraries log through tracing), and fails with errors.
#![warn(clippy::unwrap_used, clippy::expect_used)]

mod affinity;
mod commands;
mod onboard_config;
mod out_dir;
mod plots;
mod services;
mod supervisor;

use std::process::ExitCode;

use clap::Parser;

use crate::commands::Command;

/// AEOS onboard: active LiDAR scanning on a yaw rotor for UAV LiDAR-inertial odometry.
#[derive(Debug, Parser)]
#[command(name = "aeos", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

fn main() -> ExitCode {
    init_logging();
    let cli = Cli::parse();
    // The stage cores split their heaviest loops in two with rayon::join. The command runs
    // on one of the pool's threads, so that a split runs its first half in place and wakes
    // one helper, instead of handing both halves to the pool from outside and sleeping.
    let pool = rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("aeos-{i}"))
        .stack_size(8 << 20)
        .build();
    let result = match pool {
        Ok(pool) => pool.install(|| commands::run(cli.command)),
        Err(e) => Err(anyhow::Error::new(e).context("cannot start the worker threads")),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            tracing::error!("{e:#}");
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info,iceoryx2=warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
}
