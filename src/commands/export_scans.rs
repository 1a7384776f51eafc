//! `aeos export-scans`: the scans that ingest assembles from a flight log, rotor-compensated
//! into the body frame, as files another odometry (KISS-ICP) can read.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use aeos_ingest::{Ingest, IngestConfig};
use aeos_replay::{FlightLog, MessageBuf, TimeOrdered};
use aeos_sim::motion::write_tum;
use aeos_types::{
    Encoder, GroundTruth, LidarPacket, LidarScan, MessageKind, Mounting, RawEncoder, RigidTransform,
};
use anyhow::Context;
use clap::Args;
use glam::DVec3;

use crate::commands::log_sensor::SensorOverride;

#[derive(Debug, Args)]
pub struct ExportScansArgs {
    /// A sensor log (sensor/lidar, sensor/encoder; sim/ground_truth if simulated).
    pub file: PathBuf,
    /// Where to write scans/NNNNNN.bin, times.txt and groundtruth.tum.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub sensor: SensorOverride,
}

/// Writes each scan as little-endian f32 rows (x, y, z, t): the point in the body frame at
/// its own rotor angle (no motion deskew) and its time in seconds after the scan start.
struct ScanWriter {
    scans_dir: PathBuf,
    mounting: Mounting,
    end_times_s: Vec<f64>,
    points: u64,
    bytes: Vec<u8>,
}

impl ScanWriter {
    fn write(&mut self, scan: &LidarScan) -> anyhow::Result<()> {
        self.bytes.clear();
        for point in scan.points() {
            let lidar = DVec3::new(f64::from(point.x), f64::from(point.y), f64::from(point.z));
            let body = self
                .mounting
                .body_from_lidar(f64::from(point.rotor_angle))
                .transform_point(lidar);
            let time_s = f64::from(point.offset_ns) * 1e-9;
            for value in [body.x, body.y, body.z, time_s] {
                self.bytes.extend_from_slice(&(value as f32).to_le_bytes());
            }
        }
        let path = self
            .scans_dir
            .join(format!("{:06}.bin", self.end_times_s.len()));
        std::fs::write(&path, &self.bytes)
            .with_context(|| format!("cannot write {}", path.display()))?;
        self.end_times_s.push(scan.end_time_ns as f64 * 1e-9);
        self.points += u64::from(scan.len);
        Ok(())
    }

    fn drain(&mut self, ingest: &mut Ingest, scan: &mut LidarScan) -> anyhow::Result<()> {
        while ingest.take_scan(scan) {
            self.write(scan)?;
        }
        Ok(())
    }
}

fn write_times(path: &Path, times_s: &[f64]) -> anyhow::Result<()> {
    let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut out = BufWriter::new(file);
    for t in times_s {
        writeln!(out, "{t:.9}").with_context(|| format!("cannot write {}", path.display()))?;
    }
    out.flush()
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Runs ingest over a recorded flight in log-time order, as `aeos lio` does, without LIO.
pub fn run(args: ExportScansArgs) -> anyhow::Result<ExitCode> {
    let log = FlightLog::open(&args.file)?;
    crate::out_dir::prepare(&args.out, "--out")?;
    let scans_dir = args.out.join("scans");
    std::fs::create_dir_all(&scans_dir)
        .with_context(|| format!("cannot create {}", scans_dir.display()))?;
    let mut ingest = Ingest::new(IngestConfig::default())?;
    let mut writer = ScanWriter {
        scans_dir,
        mounting: args.sensor.resolve(&log)?.mounting,
        end_times_s: Vec::new(),
        points: 0,
        bytes: Vec::new(),
    };
    let mut scan = bytemuck::zeroed_box::<LidarScan>();
    let mut encoder: Encoder = bytemuck::Zeroable::zeroed();
    let mut buf = MessageBuf::new(MessageKind::LidarPacket);
    let mut truth: Vec<(f64, RigidTransform)> = Vec::new();
    let mut problems = 0u64;
    let kinds = [
        MessageKind::LidarPacket,
        MessageKind::RawEncoder,
        MessageKind::GroundTruth,
    ];
    for record in TimeOrdered::new(log.raw_records(Some(&kinds)), 1_000_000_000) {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                tracing::warn!("{e}");
                problems += 1;
                continue;
            }
        };
        buf.fill(record.kind, &record.data);
        let step = match record.kind {
            MessageKind::RawEncoder => buf
                .view::<RawEncoder>()
                .map_or(Ok(()), |raw| ingest.push_encoder(raw, &mut encoder)),
            MessageKind::LidarPacket => buf
                .view::<LidarPacket>()
                .map_or(Ok(()), |packet| ingest.push_packet(packet)),
            MessageKind::GroundTruth => {
                if let Some(t) = buf.view::<GroundTruth>() {
                    truth.push((
                        t.time_ns as f64 * 1e-9,
                        RigidTransform::from_position_xyzw(t.position, t.orientation),
                    ));
                }
                Ok(())
            }
            _ => Ok(()),
        };
        if let Err(e) = step {
            tracing::warn!("{}: {e}", record.kind.topic());
            problems += 1;
        }
        writer.drain(&mut ingest, &mut scan)?;
    }
    ingest.finish();
    writer.drain(&mut ingest, &mut scan)?;

    let times_path = args.out.join("times.txt");
    write_times(&times_path, &writer.end_times_s)?;
    if !truth.is_empty() {
        write_tum(&args.out.join("groundtruth.tum"), &truth)?;
    }
    println!(
        "{} scans ({} points) in {}, end times in {}, {} ground-truth poses ({problems} problem(s) skipped)",
        writer.end_times_s.len(),
        writer.points,
        writer.scans_dir.display(),
        times_path.display(),
        truth.len()
    );
    Ok(ExitCode::SUCCESS)
}
