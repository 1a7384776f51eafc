//! `aeos fly --lockstep`: the simulator and every stage core in one process, one scan at a
//! time, deterministic; the log it writes holds what the recorder would record.

use std::path::Path;

use aeos_bus::monotonic_ns;
use aeos_ingest::IngestConfig;
use aeos_pipeline::{ActiveChain, ActiveChainConfig, OdometryChain, OdometryOutput};
use aeos_replay::{FlightWriter, MessageBuf, WriterOptions};
use aeos_sim::{Sim, SimConfig};
use aeos_types::{GroundTruth, LidarPacket, Message, MessageKind, Stage};
use indicatif::ProgressBar;

use crate::commands::sim::{fill_ground_truth, FlightArgs};

pub struct LockstepFlight<'a> {
    pub flight: &'a FlightArgs,
    pub lio: aeos_lio::odometry::LioConfig,
    pub active: ActiveChainConfig,
    pub duration_s: f64,
    pub initial_rotor_speed: f64,
}

/// Flies and writes `log`; returns the number of scans flown.
pub fn fly(setup: LockstepFlight<'_>, log: &Path, bar: &ProgressBar) -> anyhow::Result<u64> {
    let (scene, trajectory) = setup.flight.load()?;
    let config = SimConfig {
        sensor: setup.flight.sensor()?,
        seed: setup.flight.seed,
        initial_rotor_speed: setup.initial_rotor_speed,
        parallel: true,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(scene, trajectory, config)?;
    let mut frame = sim.new_frame();
    let mut odometry_chain =
        OdometryChain::new(IngestConfig::default(), setup.lio)?.with_clock(monotonic_ns);
    let mut active = ActiveChain::new(setup.active)?;
    let mut writer = FlightWriter::create(log, WriterOptions::default())?;
    let mut packet_buf = MessageBuf::new(MessageKind::LidarPacket);
    let mut out_buf = MessageBuf::new(MessageKind::Odometry);
    let end_ns = sim.trajectory().start_ns() + (setup.duration_s * 1e9) as u64;
    let mut command: Option<f64> = None;
    let mut rotor_angle = 0.0;
    let mut scans = 0u64;
    let mut failure: Option<anyhow::Error> = None;
    while sim.time_ns() < end_ns.min(sim.trajectory().end_ns()) {
        if !sim.step(command, &mut frame)? {
            break;
        }
        for raw in &frame.imu {
            if let Err(e) = odometry_chain.push_raw_imu(raw) {
                tracing::warn!("sensor/imu: {e}");
            }
        }
        for raw in &frame.encoder {
            match odometry_chain.push_raw_encoder(raw) {
                Ok(encoder) => {
                    rotor_angle = encoder.angle;
                    write(&mut writer, &mut out_buf, encoder)?;
                }
                Err(e) => tracing::warn!("sensor/encoder: {e}"),
            }
        }
        for packet in frame.packets() {
            packet_buf.fill(
                MessageKind::LidarPacket,
                &bytemuck::bytes_of(packet)[..packet.used_len()],
            );
            let Some(stamped) = packet_buf.view_mut::<LidarPacket>() else {
                continue;
            };
            stamped.trace.stamp(Stage::Source, monotonic_ns());
            let Some(packet) = packet_buf.view::<LidarPacket>() else {
                continue;
            };
            let pushed = odometry_chain.push_packet(packet, |out: OdometryOutput<'_>| {
                let step = || -> anyhow::Result<()> {
                    let (_, odometry, registered) = match out.result {
                        Ok(ok) => ok,
                        Err(e) => {
                            tracing::warn!("lidar/scan: {e}");
                            return Ok(());
                        }
                    };
                    write(&mut writer, &mut out_buf, registered)?;
                    write(&mut writer, &mut out_buf, odometry)?;
                    active.push_registered(registered);
                    let outputs = active.step(odometry, rotor_angle, &mut monotonic_ns)?;
                    command = Some(outputs.command.angular_velocity);
                    write(&mut writer, &mut out_buf, outputs.profile)?;
                    write(&mut writer, &mut out_buf, outputs.command)?;
                    Ok(())
                };
                if let Err(e) = step() {
                    failure.get_or_insert(e);
                }
            });
            if let Err(e) = pushed {
                tracing::warn!("sensor/lidar: {e}");
            }
            if let Some(e) = failure.take() {
                return Err(e);
            }
        }
        out_buf.fill(MessageKind::GroundTruth, &[]);
        if let Some(truth) = out_buf.view_mut::<GroundTruth>() {
            fill_ground_truth(truth, &frame);
        }
        writer.write(&out_buf, 0)?;
        scans += 1;
        bar.inc(1);
    }
    writer.finish()?;
    Ok(scans)
}

fn write<T: Message>(
    writer: &mut FlightWriter,
    buf: &mut MessageBuf,
    message: &T,
) -> anyhow::Result<()> {
    let kind = MessageKind::from_topic(T::TOPIC)
        .ok_or_else(|| anyhow::anyhow!("{} is not a logged topic", T::TOPIC))?;
    buf.fill(kind, &bytemuck::bytes_of(message)[..message.used_len()]);
    writer.write(buf, 0)?;
    Ok(())
}
