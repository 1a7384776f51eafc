//! `aeos export-bag`: a flight as a ROS 2 bag (MCAP, CDR) for rviz2, Foxglove and evo. The
//! estimate is the one `aeos lio` computes from the log's sensor data, with the same chain.

use std::path::PathBuf;
use std::process::ExitCode;

use aeos_ingest::IngestConfig;
use aeos_pipeline::OdometryChain;
use aeos_replay::ros2::{BagError, BagWriter, ODOMETRY_TOPIC};
use aeos_replay::FlightLog;
use aeos_types::{GroundTruth, LidarPacket, RawEncoder, RawImu};
use clap::Args;

use crate::commands::log_sensor::SensorOverride;
use crate::commands::offline_chain::{run_chain, ChainEvent};
use crate::onboard_config::OnboardConfig;

#[derive(Debug, Args)]
pub struct ExportBagArgs {
    /// A flight log (sensor/lidar, sensor/imu, sensor/encoder; sim/ground_truth if simulated).
    pub file: PathBuf,
    /// The bag directory to write (metadata.yaml and one MCAP file).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub sensor: SensorOverride,
    /// Onboard configuration whose `[lio]` settings are used (default: config/onboard.toml
    /// if present).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn run(args: ExportBagArgs) -> anyhow::Result<ExitCode> {
    let log = FlightLog::open(&args.file)?;
    let sensor = args.sensor.resolve(&log)?;
    let (config, _) = OnboardConfig::load_or_default(args.config.as_deref())?;
    let mut chain = OdometryChain::new(IngestConfig::default(), config.lio.to_config(&sensor)?)?;
    crate::out_dir::prepare(&args.out, "--out")?;
    let mut bag = BagWriter::create(&args.out, sensor.mounting)?;
    let mut failed: Option<BagError> = None;
    let mut skipped_scans = 0u64;
    let run = run_chain(&log, &mut chain, |event| {
        if failed.is_some() {
            return;
        }
        let written = match event {
            ChainEvent::Record(buf) => {
                if let Some(p) = buf.view::<LidarPacket>() {
                    bag.lidar_packet(p)
                } else if let Some(imu) = buf.view::<RawImu>() {
                    bag.imu(imu)
                } else if let Some(e) = buf.view::<RawEncoder>() {
                    bag.encoder(e)
                } else if let Some(t) = buf.view::<GroundTruth>() {
                    bag.truth(t)
                } else {
                    Ok(())
                }
            }
            ChainEvent::Scan(out) => match out.result {
                Ok((_, odometry, registered)) => bag
                    .odometry(odometry)
                    .and_then(|()| bag.registered(registered)),
                Err(e) => {
                    tracing::warn!("{e}");
                    skipped_scans += 1;
                    Ok(())
                }
            },
        };
        if let Err(e) = written {
            failed = Some(e);
        }
    });
    if let Some(e) = failed {
        return Err(e.into());
    }
    let report = bag.finish()?;
    for (topic, (msgtype, messages)) in &report.topics {
        println!("{topic:<22} {msgtype:<28} {messages:>8}");
    }
    println!(
        "wrote {} ({} problem(s) skipped); the estimate is {ODOMETRY_TOPIC}",
        report.dir.display(),
        run.problems + skipped_scans
    );
    Ok(ExitCode::SUCCESS)
}
