//! A flown log -> trajectories, APE, per-stage latency, drops: `summary.json`.

use std::collections::BTreeMap;
use std::path::Path;

use aeos_bench::ape::ape_se3_or_origin;
use aeos_replay::{FlightLog, MessageBuf};
use aeos_sim::motion::{write_tum, TumSample};
use aeos_types::RigidTransform;
use aeos_types::{Encoder, GroundTruth, MessageKind, MotorCommand, Odometry, UncertaintyProfile};
use anyhow::Context;
use glam::{DQuat, DVec3};
use serde::Serialize;

use crate::commands::latency_stats::{LatencyUs, StageLatencies};

/// What `summary.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct FlightSummary {
    pub policy: String,
    pub scene: String,
    pub sensor: String,
    pub mode: String,
    pub ape_rmse_m: Option<f64>,
    pub ape_mean_m: Option<f64>,
    pub ape_max_m: Option<f64>,
    pub ape_alignment: String,
    pub length_m: f64,
    pub duration_s: f64,
    /// Scans the simulator produced (one ground-truth pose each).
    pub scans: u64,
    pub odometry: u64,
    pub commands: u64,
    /// Scans that produced no motor command.
    pub dropped: u64,
    pub mean_rotor_speed_rad_s: f64,
    pub latency_us: BTreeMap<String, LatencyUs>,
    /// Every stage that ended unasked during the flight (and was restarted): a flight with
    /// a fault exits non-zero.
    #[serde(default)]
    pub faults: Vec<String>,
}

/// The time series the plots draw.
#[derive(Default)]
pub struct FlightSeries {
    pub truth: Vec<TumSample>,
    pub estimate: Vec<TumSample>,
    /// (time s, aligned estimate position, error m) per matched pose.
    pub errors: Vec<(f64, DVec3, f64)>,
    /// (time s, rotor angle rad, rotor speed rad/s) from the encoder.
    pub rotor: Vec<(f64, f64, f64)>,
    /// (time s, commanded speed rad/s).
    pub commands: Vec<(f64, f64)>,
    pub last_profile: Option<Box<UncertaintyProfile>>,
}

pub struct Labels<'a> {
    pub policy: &'a str,
    pub scene: &'a str,
    pub sensor: &'a str,
    pub mode: &'a str,
}

/// Reads the flight, writes `estimate.tum` and `groundtruth.tum` into `out`.
pub fn analyse(
    log_path: &Path,
    out: &Path,
    labels: Labels<'_>,
) -> anyhow::Result<(FlightSummary, FlightSeries)> {
    let log = FlightLog::open(log_path)?;
    let kinds = [
        MessageKind::GroundTruth,
        MessageKind::Odometry,
        MessageKind::MotorCommand,
        MessageKind::Encoder,
        MessageKind::UncertaintyProfile,
    ];
    let mut series = FlightSeries::default();
    let mut buf = MessageBuf::new(MessageKind::Odometry);
    let mut latencies = StageLatencies::new(None, None);
    let mut problems = 0u64;
    for record in log.raw_records(Some(&kinds)) {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                tracing::warn!("{}: {e}", log_path.display());
                problems += 1;
                continue;
            }
        };
        buf.fill(record.kind, &record.data);
        match record.kind {
            MessageKind::GroundTruth => {
                if let Some(t) = buf.view::<GroundTruth>() {
                    series
                        .truth
                        .push(stamped_pose(t.time_ns, t.position, t.orientation));
                }
            }
            MessageKind::Odometry => {
                if let Some(o) = buf.view::<Odometry>() {
                    series
                        .estimate
                        .push(stamped_pose(o.time_ns, o.position, o.orientation));
                }
            }
            MessageKind::Encoder => {
                if let Some(e) = buf.view::<Encoder>() {
                    series
                        .rotor
                        .push((e.time_ns as f64 * 1e-9, e.angle, e.velocity));
                }
            }
            MessageKind::UncertaintyProfile => {
                if let Some(p) = buf.view::<UncertaintyProfile>() {
                    series.last_profile = Some(Box::new(*p));
                }
            }
            MessageKind::MotorCommand => {
                if let Some(c) = buf.view::<MotorCommand>() {
                    series
                        .commands
                        .push((c.time_ns as f64 * 1e-9, c.angular_velocity));
                    latencies.add(c);
                }
            }
            _ => {}
        }
    }
    if problems > 0 {
        tracing::warn!(
            "{problems} unreadable record(s) in {} skipped",
            log_path.display()
        );
    }
    if series.truth.is_empty() {
        anyhow::bail!(
            "{} has no sim/ground_truth: nothing to evaluate against",
            log_path.display()
        );
    }
    let poses = |samples: &[TumSample]| -> Vec<(f64, RigidTransform)> {
        samples
            .iter()
            .map(|s| (s.time_s, RigidTransform::new(s.orientation, s.position)))
            .collect()
    };
    write_tum(&out.join("groundtruth.tum"), &poses(&series.truth))
        .with_context(|| format!("cannot write {}", out.join("groundtruth.tum").display()))?;
    write_tum(&out.join("estimate.tum"), &poses(&series.estimate))
        .with_context(|| format!("cannot write {}", out.join("estimate.tum").display()))?;

    let (result, alignment) = ape_se3_or_origin(&series.truth, &series.estimate);
    if let Some(r) = &result {
        series.errors = r
            .per_pair
            .iter()
            .map(|&(_, e, p, err)| (series.estimate[e].time_s, p, err))
            .collect();
    }
    let length_m = series
        .truth
        .windows(2)
        .map(|w| (w[1].position - w[0].position).length())
        .sum();
    let duration_s = match (series.truth.first(), series.truth.last()) {
        (Some(a), Some(b)) => b.time_s - a.time_s,
        _ => 0.0,
    };
    let speeds: Vec<f64> = series.rotor.iter().map(|r| r.2.abs()).collect();
    let summary = FlightSummary {
        policy: labels.policy.to_string(),
        scene: labels.scene.to_string(),
        sensor: labels.sensor.to_string(),
        mode: labels.mode.to_string(),
        ape_rmse_m: result.as_ref().map(|r| r.rmse),
        ape_mean_m: result.as_ref().map(|r| r.mean),
        ape_max_m: result.as_ref().map(|r| r.max),
        ape_alignment: alignment.to_string(),
        length_m,
        duration_s,
        scans: series.truth.len() as u64,
        odometry: series.estimate.len() as u64,
        commands: series.commands.len() as u64,
        dropped: (series.truth.len() as u64).saturating_sub(series.commands.len() as u64),
        mean_rotor_speed_rad_s: speeds.iter().sum::<f64>() / speeds.len().max(1) as f64,
        latency_us: latencies.summary(),
        faults: Vec::new(),
    };
    Ok((summary, series))
}

/// A wire pose (position, quaternion x, y, z, w) at `time_ns` as a trajectory sample.
pub fn stamped_pose(time_ns: u64, position: [f64; 3], orientation: [f64; 4]) -> TumSample {
    let [x, y, z, w] = orientation;
    TumSample {
        time_s: time_ns as f64 * 1e-9,
        position: DVec3::from(position),
        orientation: DQuat::from_xyzw(x, y, z, w),
    }
}
