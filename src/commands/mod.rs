//! The subcommands of `aeos`; each file is one command's thin shell over a library.

mod ape;
mod bag_input;
mod bag_tools;
mod bench;
mod bench_cost_map;
mod bench_latency;
mod bench_latency_scenes;
mod bench_lio_soak;
mod bench_policies;
mod doctor;
mod eval;
mod export_bag;
mod export_scans;
pub mod fly;
mod import_bag;
pub mod latency_stats;
mod lio;
mod log;
pub mod log_sensor;
mod offline_chain;
mod record;
mod replay;
mod service;
pub use service::ServiceName;
pub mod sim;
mod stress;
mod train;
mod up;

use std::process::ExitCode;

use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fly a closed-loop simulated flight with a scanning policy; report APE and latency.
    Fly(fly::FlyArgs),
    /// Start the onboard services and keep them running (restart on crash, stop on Ctrl-C).
    Up(up::UpArgs),
    /// Run one pipeline stage as its own process.
    Service(service::ServiceArgs),
    /// Record bus topics into an MCAP flight log.
    Record(record::RecordArgs),
    /// Publish a recorded flight log on the bus on its recorded schedule.
    Replay(replay::ReplayArgs),
    /// Run ingest and LiDAR-inertial odometry over a recorded flight; write TUM trajectories.
    Lio(lio::LioArgs),
    /// Run ingest over a recorded flight; write each scan in the body frame for other odometry.
    ExportScans(export_scans::ExportScansArgs),
    /// Convert a ROS 2 bag (MCAP, CDR) into a flight log.
    ImportBag(import_bag::ImportBagArgs),
    /// Write a flight as a ROS 2 bag: estimate, registered scans, sensors, tf, truth.
    ExportBag(export_bag::ExportBagArgs),
    /// The topics, types and message counts of a ROS 2 bag.
    BagInfo(bag_tools::BagInfoArgs),
    /// A ROS 2 bag's Odometry topic as a TUM trajectory.
    BagTum(bag_tools::BagTumArgs),
    /// Inspect or generate flight logs.
    #[command(subcommand)]
    Log(log::LogCommand),
    /// The simulator: scenes, pictures, recorded flights.
    #[command(subcommand)]
    Sim(sim::SimCommand),
    /// Benchmarks that print latency percentiles.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// The paper's evaluation: every scene, policy, sensor and noise seed; resumable.
    Eval(eval::EvalArgs),
    /// Absolute pose error of an estimated trajectory against a reference, as evo_ape computes it.
    Ape(ape::ApeArgs),
    /// Train the learned cost map: PPO through the differentiable MPC; resumable.
    Train(train::TrainArgs),
    /// Check what an onboard deployment needs (shared memory, real-time, UDP buffers,
    /// serial ports, the Mid-360's network) and say how to fix what is missing.
    Doctor(doctor::DoctorArgs),
}

pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Fly(args) => fly::run(args),
        Command::Up(args) => up::run(args),
        Command::Service(args) => service::run(args),
        Command::Record(args) => record::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Lio(args) => lio::run(args),
        Command::ExportScans(args) => export_scans::run(args),
        Command::ImportBag(args) => import_bag::run(args),
        Command::BagInfo(args) => bag_tools::info(args),
        Command::BagTum(args) => bag_tools::tum(args),
        Command::ExportBag(args) => export_bag::run(args),
        Command::Log(command) => log::run(command),
        Command::Sim(command) => sim::run(command),
        Command::Bench(command) => bench::run(command),
        Command::Eval(args) => eval::run(args),
        Command::Ape(args) => ape::run(args),
        Command::Train(args) => train::run(args),
        Command::Doctor(args) => doctor::run(args),
    }
}

/// Splits `a,b c` style topic lists given once or repeatedly.
pub fn split_topics(topics: &[String]) -> Vec<String> {
    topics
        .iter()
        .flat_map(|t| t.split(','))
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(str::to_string)
        .collect()
}

/// Prints problems found in a file: the first ten in full, then how many more.
pub fn print_errors(errors: &[String]) {
    const SHOWN: usize = 10;
    for e in errors.iter().take(SHOWN) {
        eprintln!("error: {e}");
    }
    if errors.len() > SHOWN {
        eprintln!("error: ... and {} more", errors.len() - SHOWN);
    }
}
