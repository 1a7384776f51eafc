//! The simulator, ingest and LIO cores in lockstep over a simulated flight: the odometry
//! follows the true trajectory.

use std::sync::Arc;

use aeos_bench::ape::{ape, Alignment};
use aeos_ingest::{Ingest, IngestConfig};
use aeos_lio::odometry::{Lio, LioConfig};
use aeos_sim::motion::{Trajectory, TumSample};
use aeos_sim::scene::{Scene, SceneKind};
use aeos_sim::{Sim, SimConfig};
use aeos_types::{Encoder, Imu, LidarScan};
use glam::{DQuat, DVec3};

const START: u64 = 1_000_000_000_000;

/// Flies `seconds` of a scene with the rotor at `omega`; returns (truth, estimate) samples.
fn fly(kind: SceneKind, seconds: f64, omega: f64) -> (Vec<TumSample>, Vec<TumSample>, usize) {
    let scene = Arc::new(Scene::generate(kind, 1).expect("scene"));
    let trajectory =
        Trajectory::along_path(&scene.path, scene.speed, 1.0, START).expect("trajectory");
    let truth_of = trajectory.clone();
    let config = SimConfig {
        initial_rotor_speed: omega,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(scene, trajectory, config).expect("sim");
    let mut frame = sim.new_frame();
    let mut ingest = Ingest::new(IngestConfig::default()).expect("ingest");
    let mut lio = Lio::new(LioConfig::default());
    let mut imu: Imu = bytemuck::Zeroable::zeroed();
    let mut encoder: Encoder = bytemuck::Zeroable::zeroed();
    let mut scan = bytemuck::zeroed_box::<LidarScan>();
    let (mut truth, mut estimate) = (Vec::new(), Vec::new());
    let mut failures = 0;
    let frames = (seconds * 10.0) as usize;
    for _ in 0..frames {
        if !sim.step(Some(omega), &mut frame).expect("step") {
            break;
        }
        for raw in &frame.imu {
            ingest.push_imu(raw, &mut imu).expect("imu");
            lio.push_imu(&imu).expect("propagate");
        }
        for raw in &frame.encoder {
            ingest.push_encoder(raw, &mut encoder).expect("encoder");
        }
        for packet in frame.packets() {
            ingest.push_packet(packet).expect("packet");
            while ingest.take_scan(&mut scan) {
                match lio.process_scan(&scan) {
                    Ok(e) => {
                        let q = e.state.rotation.quaternion();
                        let t = e.time_ns as f64 * 1e-9;
                        estimate.push(TumSample {
                            time_s: t,
                            position: DVec3::new(
                                e.state.position.x,
                                e.state.position.y,
                                e.state.position.z,
                            ),
                            orientation: DQuat::from_xyzw(q.i, q.j, q.k, q.w),
                        });
                        let pose = truth_of.pose_at(e.time_ns);
                        truth.push(TumSample {
                            time_s: t,
                            position: pose.translation,
                            orientation: pose.rotation,
                        });
                    }
                    Err(e) => {
                        eprintln!("{e}");
                        failures += 1;
                    }
                }
            }
        }
    }
    (truth, estimate, failures)
}

#[test]
fn lio_follows_a_simulated_flight_through_the_road_tunnel() {
    let (truth, estimate, failures) = fly(SceneKind::RoadTunnel, 20.0, 8.0);
    let length: f64 = truth
        .windows(2)
        .map(|w| (w[1].position - w[0].position).length())
        .sum();
    let result = ape(&truth, &estimate, Alignment::Se3, 0.01, 0.0).expect("ape");
    eprintln!(
        "road tunnel 20 s at 8 rad/s: {} scans, {failures} failed, {length:.1} m, APE rmse {:.3} m, max {:.3} m ({:.2} % of distance)",
        estimate.len(),
        result.rmse,
        result.max,
        100.0 * result.rmse / length.max(1e-9)
    );
    assert!(failures <= 1, "{failures} scans failed");
    assert!(estimate.len() >= 190, "{} scans", estimate.len());
    assert!(
        result.rmse < 0.5,
        "APE rmse {} m over {length} m",
        result.rmse
    );
}
