use std::path::PathBuf;
use std::process::ExitCode;

use aeos_bus::{Bus, BusConfig};
use clap::{Args, ValueEnum};

use aeos_controller::ControllerStage;
use aeos_ingest::IngestStage;
use aeos_lio::LioStage;
use aeos_panorama::PanoramaStage;
use aeos_types::MonotonicClock;
use aeos_uncertainty::{SensorFov, UncertaintyStage};

use crate::onboard_config::OnboardConfig;
use crate::services::runner::run as run_stage;

#[derive(Debug, Args)]
pub struct ServiceArgs {
    /// The stage to run.
    pub name: ServiceName,
    /// Onboard configuration (default: config/onboard.toml if present, else built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ServiceName {
    /// Raw packets, IMU and encoder -> scans with per-point time and rotor angle.
    Ingest,
    /// Scans and IMU -> odometry (pose, velocity, 6x6 covariance) and the registered scan.
    Lio,
    /// Registered scans and odometry -> panoramic depth maps around the body.
    Panorama,
    /// Panoramas -> pose uncertainty over rotor angles.
    Uncertainty,
    /// Uncertainty, panorama and odometry -> rotor speed commands.
    Controller,
    /// The simulator in real time: publishes sensor/* and sim/ground_truth, obeys control/motor.
    Sim,
    /// The Livox Mid-360 on Ethernet: its datagrams -> sensor/lidar and sensor/imu.
    Livox,
    /// lio/odometry -> the autopilot as MAVLink ODOMETRY (PX4 external vision), with heartbeat.
    Mavlink,
    /// The rotor's microcontroller over serial: encoder (and IMU) in, control/motor out.
    Rotor,
}

pub fn run(args: ServiceArgs) -> anyhow::Result<ExitCode> {
    let (config, _) = OnboardConfig::load_or_default(args.config.as_deref())?;
    let bus = Bus::open(BusConfig::from_env(), service_node_name(args.name))?;
    match args.name {
        ServiceName::Ingest => run_stage(&bus, IngestStage::new(config.ingest, &MonotonicClock)?)?,
        ServiceName::Lio => {
            if config.supervisor.pin_lio_threads {
                pin_lio_threads();
            }
            let sensor = config.sensor_model()?;
            let journal =
                crate::services::lio_journal::StateJournal::for_domain(&bus.config().domain)?;
            let stage = LioStage::new(config.lio.to_config(&sensor)?);
            run_stage(
                &bus,
                crate::services::lio_journal::JournaledLio::new(stage, journal),
            )?
        }
        ServiceName::Panorama => run_stage(&bus, PanoramaStage::new(config.panorama)?)?,
        ServiceName::Uncertainty => {
            let fov = SensorFov::of(&config.sensor_model()?);
            run_stage(&bus, UncertaintyStage::new(fov, config.uncertainty)?)?
        }
        ServiceName::Controller => {
            let stage = ControllerStage::new(config.controller)?;
            tracing::info!(policy = %stage.controller().config().policy, "controller: configured");
            run_stage(&bus, stage)?
        }
        ServiceName::Sim => {
            let sensor = config.sensor_model()?;
            crate::services::sim::run(&bus, config.sim, sensor, &config.livox)?
        }
        ServiceName::Livox => crate::services::livox::run(&bus, config.livox)?,
        ServiceName::Mavlink => aeos_mavlink::run(&bus, config.mavlink)?,
        ServiceName::Rotor => aeos_rotor::run(&bus, config.rotor)?,
    }
    Ok(ExitCode::SUCCESS)
}

fn service_node_name(name: ServiceName) -> &'static str {
    match name {
        ServiceName::Ingest => "ingest",
        ServiceName::Lio => "lio",
        ServiceName::Panorama => "panorama",
        ServiceName::Uncertainty => "uncertainty",
        ServiceName::Controller => "controller",
        ServiceName::Sim => "sim",
        ServiceName::Livox => "livox",
        ServiceName::Mavlink => "mavlink",
        ServiceName::Rotor => "rotor",
    }
}

fn pin_lio_threads() {
    match crate::affinity::pin_pool_threads() {
        Ok(cpus) if cpus.is_empty() => tracing::info!("lio: one core, threads not pinned"),
        Ok(cpus) => tracing::info!(?cpus, "lio: worker threads pinned, one per core"),
        Err(e) => tracing::warn!("lio: threads left to the scheduler: {e:#}"),
    }
}
