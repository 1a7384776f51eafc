//! Odometry accuracy on simulated flights: the simulator, ingest and LIO cores in lockstep,
//! APE (SE(3)-aligned, as evo computes it) against the simulator's truth.

use std::sync::Arc;

use aeos_ingest::{Ingest, IngestConfig};
use aeos_lio::odometry::{Lio, LioConfig};
use aeos_sim::motion::{Trajectory, TumSample};
use aeos_sim::scene::{Scene, SceneKind};
use aeos_sim::{Sim, SimConfig};
use aeos_types::{Encoder, Imu, LidarScan};
use glam::{DQuat, DVec3};

use crate::ape::{ape_se3_or_origin, ApeResult};

const START: u64 = 1_000_000_000_000;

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

/// Flies `seconds` of a scene with the rotor at `rotor_speed` (rad/s).
pub fn fly_lockstep(
    kind: SceneKind,
    seconds: f64,
    rotor_speed: f64,
    seed: u64,
) -> Result<LockstepFlight, String> {
    let scene = Arc::new(Scene::generate(kind, seed).map_err(|e| e.to_string())?);
    let trajectory =
        Trajectory::along_path(&scene.path, scene.speed, 1.0, START).map_err(|e| e.to_string())?;
    let truth_of = trajectory.clone();
    let config = SimConfig {
        seed,
        initial_rotor_speed: rotor_speed,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(scene, trajectory, config).map_err(|e| e.to_string())?;
    let mut frame = sim.new_frame();
    let mut ingest = Ingest::new(IngestConfig::default()).map_err(|e| e.to_string())?;
    let mut lio = Lio::new(LioConfig::default());
    let mut imu: Imu = bytemuck::Zeroable::zeroed();
    let mut encoder: Encoder = bytemuck::Zeroable::zeroed();
    let mut scan = bytemuck::zeroed_box::<LidarScan>();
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
    for _ in 0..(seconds * 10.0) as usize {
        if !sim
            .step(Some(rotor_speed), &mut frame)
            .map_err(|e| e.to_string())?
        {
            break;
        }
        for raw in &frame.imu {
            ingest.push_imu(raw, &mut imu).map_err(|e| e.to_string())?;
            lio.push_imu(&imu).map_err(|e| e.to_string())?;
        }
        for raw in &frame.encoder {
            ingest
                .push_encoder(raw, &mut encoder)
                .map_err(|e| e.to_string())?;
        }
        for packet in frame.packets() {
            ingest.push_packet(packet).map_err(|e| e.to_string())?;
            while ingest.take_scan(&mut scan) {
                let started = std::time::Instant::now();
                // The odometry splits its loops over rayon threads: the process's CPU
                // time counts them all (nothing else runs during the scan).
                let cpu_started = process_cpu_ns();
                let result = lio.process_scan(&scan);
                flight
                    .scan_cpu_ms
                    .push((process_cpu_ns() - cpu_started) as f64 * 1e-6);
                flight
                    .scan_times_ms
                    .push(started.elapsed().as_secs_f64() * 1e3);
                flight.scan_points.push(scan.points().len());
                match result {
                    Ok(e) => {
                        if let Some(u) = &e.update {
                            tracing::debug!(
                                "scan {}: {} points used, {} iterations, {} associations, {} matched",
                                scan.trace.seq, e.points_used, u.iterations, u.associations, u.matched
                            );
                        }
                        let q = e.state.rotation.quaternion();
                        let t = e.time_ns as f64 * 1e-9;
                        flight.estimate.push(TumSample {
                            time_s: t,
                            position: DVec3::new(
                                e.state.position.x,
                                e.state.position.y,
                                e.state.position.z,
                            ),
                            orientation: DQuat::from_xyzw(q.i, q.j, q.k, q.w),
                        });
                        let pose = truth_of.pose_at(e.time_ns);
                        flight.truth.push(TumSample {
                            time_s: t,
                            position: pose.translation,
                            orientation: pose.rotation,
                        });
                    }
                    Err(e) => {
                        tracing::warn!("{}: {e}", kind.name());
                        flight.failed_scans += 1;
                    }
                }
            }
        }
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

/// CPU time consumed by all threads of this process, ns.
pub fn process_cpu_ns() -> u64 {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid clock id and a valid out-pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut now) };
    if rc != 0 {
        return 0;
    }
    now.tv_sec as u64 * 1_000_000_000 + now.tv_nsec as u64
}
