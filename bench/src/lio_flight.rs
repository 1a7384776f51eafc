//! Odometry accuracy on simulated flights: the simulator, ingest and LIO cores in lockstep,
//! APE (SE(3)-aligned, as evo computes it) against the simulator's truth.

use aeos_ingest::IngestConfig;
use aeos_lio::odometry::LioConfig;
use aeos_pipeline::{ClosedLoop, ClosedLoopConfig, Produced, Recorder, Start};
use aeos_sim::motion::TumSample;
use aeos_sim::scene::SceneKind;
use aeos_sim::{FlightPlan, SimConfig};
use aeos_types::MonotonicClock;
use glam::{DQuat, DVec3};

use crate::ape::{ape_se3_or_origin, ApeResult};

/// The truth and the estimate at each scan's end, and what went wrong.
pub struct LockstepFlight {
    pub scene: &'static str,
    pub truth: Vec<TumSample>,
    pub estimate: Vec<TumSample>,
    pub failed_scans: usize,
    pub length_m: f64,
    pub ape: Option<ApeResult>,
    /// How the estimate was aligned: SE(3) (Umeyama), or by the first pose when the flight
    /// is a straight line and Umeyama is degenerate (evo's `--align_origin`).
    pub alignment: &'static str,
    /// Wall time of each `Lio::process_scan` call, ms, and the scan's point count.
    pub scan_times_ms: Vec<f64>,
    /// CPU time of the same calls on this thread, ms: what preemption on a busy machine
    /// does not inflate.
    pub scan_cpu_ms: Vec<f64>,
    pub scan_points: Vec<usize>,
}

/// Flies `seconds` of a scene with the rotor at `rotor_speed` (rad/s): the closed loop
/// with the odometry alone, the rotor commanded at a fixed speed.
pub fn fly_lockstep(
    kind: SceneKind,
    seconds: f64,
    rotor_speed: f64,
    seed: u64,
) -> Result<LockstepFlight, String> {
    let plan = FlightPlan {
        scene: Some(kind.name().to_string()),
        seed,
        ..FlightPlan::default()
    };
    let (scene, trajectory) = plan.load().map_err(|e| e.to_string())?;
    let config = ClosedLoopConfig {
        sim: SimConfig {
            seed,
            initial_rotor_speed: rotor_speed,
            ..SimConfig::default()
        },
        ingest: IngestConfig::default(),
        lio: LioConfig::default(),
        active: None,
        start: Start::AtRest,
    };
    let mut closed_loop = ClosedLoop::new(scene, trajectory, config).map_err(|e| e.to_string())?;
    let mut flight = LockstepFlight {
        scene: kind.name(),
        truth: Vec::new(),
        estimate: Vec::new(),
        failed_scans: 0,
        length_m: 0.0,
        ape: None,
        alignment: "se3",
        scan_times_ms: Vec::new(),
        scan_cpu_ms: Vec::new(),
        scan_points: Vec::new(),
    };
    let mut estimates: Vec<(u64, DVec3, DQuat)> = Vec::new();
    let mut recorder = FlightRecorder {
        flight: &mut flight,
        estimates: &mut estimates,
    };
    for _ in 0..(seconds * 10.0) as usize {
        let stepped = closed_loop
            .step(Some(rotor_speed), &MonotonicClock, &mut recorder)
            .map_err(|e| format!("{}: {e}", kind.name()))?;
        if stepped.is_none() {
            break;
        }
    }
    for (time_ns, position, orientation) in estimates {
        let t = time_ns as f64 * 1e-9;
        flight.estimate.push(TumSample {
            time_s: t,
            position,
            orientation,
        });
        let pose = closed_loop.true_state_at(time_ns).pose;
        flight.truth.push(TumSample {
            time_s: t,
            position: pose.translation,
            orientation: pose.rotation,
        });
    }
    flight.length_m = flight
        .truth
        .windows(2)
        .map(|w| (w[1].position - w[0].position).length())
        .sum();
    let (result, alignment) = ape_se3_or_origin(&flight.truth, &flight.estimate);
    flight.ape = result;
    flight.alignment = alignment;
    Ok(flight)
}

/// Keeps each scan's timing and each estimate.
struct FlightRecorder<'a> {
    flight: &'a mut LockstepFlight,
    estimates: &'a mut Vec<(u64, DVec3, DQuat)>,
}

impl Recorder for FlightRecorder<'_> {
    fn record(
        &mut self,
        produced: Produced<'_>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        match produced {
            Produced::Scan(scan) => {
                self.flight.scan_cpu_ms.push(scan.cpu_ns as f64 * 1e-6);
                self.flight.scan_times_ms.push(scan.wall_ns as f64 * 1e-6);
                self.flight.scan_points.push(scan.points);
                if !scan.estimated {
                    self.flight.failed_scans += 1;
                }
            }
            Produced::Odometry(odometry) => {
                let [x, y, z, w] = odometry.orientation;
                self.estimates.push((
                    odometry.time_ns,
                    DVec3::from(odometry.position),
                    DQuat::from_xyzw(x, y, z, w),
                ));
            }
            _ => {}
        }
        Ok(())
    }
}
