use std::path::PathBuf;
use std::process::ExitCode;

use aeos_bench::ape::{ape, Alignment};
use aeos_ingest::IngestConfig;
use aeos_pipeline::OdometryChain;
use aeos_replay::FlightLog;
use aeos_sim::motion::{write_tum, TumSample};
use aeos_types::{GroundTruth, RigidTransform};
use clap::Args;

use crate::commands::log_sensor::SensorOverride;
use crate::commands::offline_chain::{run_chain, ChainEvent};
use crate::onboard_config::OnboardConfig;

#[derive(Debug, Args)]
pub struct LioArgs {
    /// A sensor log (sensor/lidar, sensor/imu, sensor/encoder; sim/ground_truth if simulated).
    pub file: PathBuf,
    /// Where to write estimate.tum (and groundtruth.tum when the log has the truth).
    #[arg(long, default_value = "out/lio")]
    pub out: PathBuf,
    #[command(flatten)]
    pub sensor: SensorOverride,
    /// Onboard configuration whose `[lio]` settings are used (default: config/onboard.toml
    /// if present); the sensor comes from the log.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Runs ingest and LIO over a recorded flight in log-time order, like the pipeline would.
pub fn run(mut args: LioArgs) -> anyhow::Result<ExitCode> {
    args.file = crate::commands::bag_input::flight_path(&args.file)?;
    let log = FlightLog::open(&args.file)?;
    crate::out_dir::prepare(&args.out, "--out")?;
    let sensor = args.sensor.resolve(&log)?;
    let (config, _) = OnboardConfig::load_or_default(args.config.as_deref())?;
    let mut chain = OdometryChain::new(IngestConfig::default(), config.lio.to_config(&sensor)?)?;
    let mut estimate: Vec<(f64, RigidTransform)> = Vec::new();
    let mut truth: Vec<(f64, RigidTransform)> = Vec::new();
    let mut skipped_scans = 0u64;
    let run = run_chain(&log, &mut chain, |event| match event {
        ChainEvent::Scan(out) => match out.result {
            Ok((_, odometry, _)) => {
                let pose =
                    RigidTransform::from_position_xyzw(odometry.position, odometry.orientation);
                estimate.push((odometry.time_ns as f64 * 1e-9, pose));
            }
            Err(e) => {
                tracing::warn!("{e}");
                skipped_scans += 1;
            }
        },
        ChainEvent::Record(buf) => {
            if let Some(t) = buf.view::<GroundTruth>() {
                truth.push((
                    t.time_ns as f64 * 1e-9,
                    RigidTransform::from_position_xyzw(t.position, t.orientation),
                ));
            }
        }
    });
    let problems = run.problems + skipped_scans;
    let estimate_path = args.out.join("estimate.tum");
    write_tum(&estimate_path, &estimate)?;
    println!(
        "{} poses in {} ({problems} problem(s) skipped)",
        estimate.len(),
        estimate_path.display()
    );
    if !truth.is_empty() {
        write_tum(&args.out.join("groundtruth.tum"), &truth)?;
    }
    if estimate.is_empty() {
        anyhow::bail!(
            "{}: no pose could be estimated ({problems} problem(s) skipped; the warnings above \
             name them). A usable log needs sensor/lidar packets and sensor/imu samples",
            args.file.display()
        );
    }
    if !truth.is_empty() {
        let truth_path = args.out.join("groundtruth.tum");
        let as_samples = |poses: &[(f64, RigidTransform)]| -> Vec<TumSample> {
            poses
                .iter()
                .map(|(t, p)| TumSample {
                    time_s: *t,
                    position: p.translation,
                    orientation: p.rotation,
                })
                .collect()
        };
        match ape(
            &as_samples(&truth),
            &as_samples(&estimate),
            Alignment::Se3,
            0.01,
            0.0,
        ) {
            Ok(r) => println!(
                "APE (se3, {} pairs) against {}: rmse {:.4} m, mean {:.4} m, max {:.4} m",
                r.pairs,
                truth_path.display(),
                r.rmse,
                r.mean,
                r.max
            ),
            Err(e) => println!("APE (se3) not computed: {e}; try `aeos ape --align none`"),
        }
    }
    Ok(ExitCode::SUCCESS)
}
