//! One evaluation flight: the closed loop in lockstep over a whole trajectory or its
//! held-out part, the trajectories kept in memory, and the flight's metrics.

use std::path::Path;
use std::sync::Arc;

use aeos_bench::ape::{ape_origin_aligned, ape_se3_or_origin};
use aeos_bench::rte::{rte, Window};
use aeos_pipeline::{ClosedLoop, ClosedLoopConfig, Produced, Recorder, Start};
use aeos_sim::motion::{write_tum, Trajectory, TumSample};
use aeos_sim::scene::Scene;
use aeos_types::{MonotonicClock, RigidTransform};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::settings::Divergence;
use super::timing::Timing;
use crate::commands::fly::report::stamped_pose;

/// Which part of the trajectory is flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Part {
    /// The whole trajectory, from rest.
    Full,
    /// The last part after the training fraction, from the true state at its start.
    HeldOut,
}

impl Part {
    pub fn name(self) -> &'static str {
        match self {
            Part::Full => "full",
            Part::HeldOut => "held-out",
        }
    }
}

/// What one flight measured (its `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightMetrics {
    pub length_m: f64,
    pub duration_s: f64,
    pub scans: u64,
    pub scans_failed: u64,
    /// SE(3)-aligned APE rmse (evo's `-a`), m; `None` without an estimate.
    pub ape_se3_m: Option<f64>,
    /// APE rmse aligned at the first pose (evo's `--align_origin`), m.
    pub ape_origin_m: Option<f64>,
    pub rte_2s_m: Option<f64>,
    pub rte_10m_m: Option<f64>,
    /// Mean relative translation error over 10 m windows, percent of the 10 m.
    pub drift_pct: Option<f64>,
    pub diverged: bool,
    /// When the divergence rule first held, s after the flight's start.
    pub diverged_at_s: Option<f64>,
    pub mean_abs_rotor_speed_rad_s: f64,
    /// Points in the LIO's map: the most at any time, and at the end (the map is bounded,
    /// so neither grows with the length flown).
    #[serde(default)]
    pub map_points_max: usize,
    #[serde(default)]
    pub map_points_end: usize,
    /// Wall time of the flight and its flight-seconds per wall-second.
    pub wall_s: f64,
}

/// A flight's series, for the pictures and the TUM files.
#[derive(Default)]
pub struct FlightTrack {
    pub truth: Vec<TumSample>,
    pub estimate: Vec<TumSample>,
    /// (time s, rotor angle rad, rotor speed rad/s), one per control period.
    pub rotor: Vec<(f64, f64, f64)>,
    /// (time s, commanded speed rad/s).
    pub commands: Vec<(f64, f64)>,
    /// Per matched pose: (time s, SE(3)-aligned estimate position, error m).
    pub errors: Vec<(f64, DVec3, f64)>,
}

/// Collects the poses and the rotor as the loop produces them.
struct TrackRecorder<'a> {
    track: &'a mut FlightTrack,
    timing: &'a Timing,
}

impl Recorder for TrackRecorder<'_> {
    fn record(
        &mut self,
        produced: Produced<'_>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        match produced {
            Produced::Odometry(o) => {
                self.track
                    .estimate
                    .push(stamped_pose(o.time_ns, o.position, o.orientation))
            }
            Produced::GroundTruth(t) => {
                self.track
                    .truth
                    .push(stamped_pose(t.time_ns, t.position, t.orientation));
                self.track
                    .rotor
                    .push((t.time_ns as f64 * 1e-9, t.rotor_angle, t.rotor_speed));
            }
            Produced::Command(c) => {
                self.track
                    .commands
                    .push((c.time_ns as f64 * 1e-9, c.angular_velocity));
                self.timing.add_command(c);
            }
            _ => {}
        }
        Ok(())
    }
}

/// The sensor time at which `fraction` of the trajectory's length has been flown.
pub fn time_at_length_fraction(trajectory: &Trajectory, fraction: f64) -> u64 {
    const STEP_NS: u64 = 50_000_000;
    let goal = trajectory.length_m() * fraction;
    let mut travelled = 0.0;
    let mut t = trajectory.start_ns();
    let mut previous = trajectory.pose_at(t).translation;
    while t + STEP_NS <= trajectory.end_ns() {
        t += STEP_NS;
        let p = trajectory.pose_at(t).translation;
        travelled += (p - previous).length();
        previous = p;
        if travelled >= goal {
            return t;
        }
    }
    trajectory.end_ns()
}

/// One flight to fly: `config` through `scene` over `part` of `trajectory`, at most
/// `max_seconds` of it.
pub struct FlightSetup<'a> {
    pub scene: Arc<Scene>,
    pub trajectory: Trajectory,
    pub config: ClosedLoopConfig,
    pub part: Part,
    pub train_fraction: f64,
    pub divergence: &'a Divergence,
    pub max_seconds: f64,
}

/// Flies `setup`, calling `progress` with the flight-seconds of each control period.
pub fn fly(
    setup: FlightSetup<'_>,
    timing: &Timing,
    progress: &dyn Fn(f64),
) -> anyhow::Result<(FlightMetrics, FlightTrack)> {
    let FlightSetup {
        scene,
        trajectory,
        mut config,
        part,
        train_fraction,
        divergence,
        max_seconds,
    } = setup;
    config.start = match part {
        Part::Full => Start::AtRest,
        Part::HeldOut => Start::FromTruth {
            at_ns: time_at_length_fraction(&trajectory, train_fraction),
        },
    };
    let wall = std::time::Instant::now();
    let mut closed_loop = ClosedLoop::new(scene, trajectory, config)?;
    let end_ns = closed_loop.time_ns() + (max_seconds * 1e9).round() as u64;
    let mut track = FlightTrack::default();
    let mut recorder = TrackRecorder {
        track: &mut track,
        timing,
    };
    let mut command: Option<f64> = None;
    let (mut scans, mut scans_failed) = (0u64, 0u64);
    let mut map_points_max = 0;
    while closed_loop.time_ns() < end_ns {
        let period = std::time::Instant::now();
        let Some(out) = closed_loop.step(command, &MonotonicClock, &mut recorder)? else {
            break;
        };
        timing.add_period(period.elapsed(), out.sim_ns);
        command = out.command.or(command);
        scans += u64::from(out.scans_estimated + out.scans_failed);
        scans_failed += u64::from(out.scans_failed);
        map_points_max = map_points_max.max(closed_loop.odometry().lio().map().point_count());
        progress(0.1);
    }
    let mut metrics = measure(&mut track, scans, scans_failed, divergence, wall.elapsed());
    metrics.map_points_max = map_points_max;
    metrics.map_points_end = closed_loop.odometry().lio().map().point_count();
    Ok((metrics, track))
}

fn measure(
    track: &mut FlightTrack,
    scans: u64,
    scans_failed: u64,
    divergence: &Divergence,
    wall: std::time::Duration,
) -> FlightMetrics {
    let (se3, _) = ape_se3_or_origin(&track.truth, &track.estimate);
    if let Some(r) = &se3 {
        track.errors = r
            .per_pair
            .iter()
            .map(|&(_, e, p, err)| (track.estimate[e].time_s, p, err))
            .collect();
    }
    let origin = ape_origin_aligned(&track.truth, &track.estimate);
    let length_m: f64 = track
        .truth
        .windows(2)
        .map(|w| (w[1].position - w[0].position).length())
        .sum();
    let start_s = track.truth.first().map_or(0.0, |s| s.time_s);
    let duration_s = track.truth.last().map_or(0.0, |s| s.time_s) - start_s;
    // The divergence rule, along the origin-aligned errors with the distance flown so far.
    let mut diverged_at_s = None;
    if let Some(r) = &origin {
        let mut travelled = 0.0;
        let mut last: Option<DVec3> = None;
        for &(reference, _, _, error) in &r.per_pair {
            let p = track.truth[reference].position;
            if let Some(q) = last {
                travelled += (p - q).length();
            }
            last = Some(p);
            if error > divergence.error_m + divergence.error_fraction * travelled {
                diverged_at_s = Some(track.truth[reference].time_s - start_s);
                break;
            }
        }
    }
    let rte_10m = rte(&track.truth, &track.estimate, Window::Metres(10.0), 0.01);
    let speeds: Vec<f64> = track.rotor.iter().map(|r| r.2.abs()).collect();
    FlightMetrics {
        length_m,
        duration_s,
        scans,
        scans_failed,
        ape_se3_m: se3.map(|r| r.rmse),
        ape_origin_m: origin.map(|r| r.rmse),
        rte_2s_m: rte(&track.truth, &track.estimate, Window::Seconds(2.0), 0.01).map(|r| r.rmse),
        rte_10m_m: rte_10m.as_ref().map(|r| r.rmse),
        drift_pct: rte_10m.map(|r| r.mean / 10.0 * 100.0),
        // No estimate at all is a divergence too.
        diverged: diverged_at_s.is_some() || track.estimate.is_empty(),
        diverged_at_s,
        mean_abs_rotor_speed_rad_s: speeds.iter().sum::<f64>() / speeds.len().max(1) as f64,
        map_points_max: 0,
        map_points_end: 0,
        wall_s: wall.as_secs_f64(),
    }
}

/// Writes `groundtruth.tum` and `estimate.tum` into `dir`.
pub fn write_tracks(track: &FlightTrack, dir: &Path) -> anyhow::Result<()> {
    let poses = |samples: &[TumSample]| -> Vec<(f64, RigidTransform)> {
        samples.iter().map(|s| (s.time_s, s.pose())).collect()
    };
    write_tum(&dir.join("groundtruth.tum"), &poses(&track.truth))?;
    write_tum(&dir.join("estimate.tum"), &poses(&track.estimate))?;
    Ok(())
}
