//! An IMU gap in the middle of a flight: LIO names it, goes on with the scans, never gives a
//! NaN pose, and is back on track once the IMU returns.

use std::sync::Arc;

use aeos_bench::ape::ape_se3_or_origin;
use aeos_ingest::{Ingest, IngestConfig};
use aeos_lio::odometry::{Lio, LioConfig};
use aeos_sim::motion::{Trajectory, TumSample};
use aeos_sim::scene::{Scene, SceneKind};
use aeos_sim::{Sim, SimConfig};
use aeos_types::{Encoder, Imu, LidarScan};
use glam::{DQuat, DVec3};

#[test]
fn a_gap_in_the_imu_is_survived() {
    let scene = Arc::new(Scene::generate(SceneKind::Building, 1).expect("scene"));
    let trajectory = Trajectory::along_path(&scene.path, scene.speed, 1.0, 1_000_000_000_000)
        .expect("trajectory");
    let truth_of = trajectory.clone();
    let mut sim = Sim::new(scene, trajectory, SimConfig::default()).expect("sim");
    let mut frame = sim.new_frame();
    let mut ingest = Ingest::new(IngestConfig::default()).expect("ingest");
    let mut lio = Lio::new(LioConfig::default());
    let mut imu: Imu = bytemuck::Zeroable::zeroed();
    let mut encoder: Encoder = bytemuck::Zeroable::zeroed();
    let mut scan = bytemuck::zeroed_box::<LidarScan>();
    let (mut truth, mut estimate) = (Vec::new(), Vec::new());
    let mut failed = 0;
    // IMU samples of frames 40..43 (0.3 s) never arrive.
    let gap = 40..43;
    for step in 0..100 {
        sim.step(Some(8.0), &mut frame).expect("step");
        for raw in &frame.imu {
            ingest.push_imu(raw, &mut imu).expect("imu");
            if !gap.contains(&step) {
                lio.push_imu(&imu).expect("imu into lio");
            }
        }
        for raw in &frame.encoder {
            ingest.push_encoder(raw, &mut encoder).expect("encoder");
        }
        for packet in frame.packets() {
            ingest.push_packet(packet).expect("packet");
            while ingest.take_scan(&mut scan) {
                match lio.process_scan(&scan) {
                    Ok(e) => {
                        assert!(e.state.is_finite(), "NaN pose at scan {}", scan.trace.seq);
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
                        eprintln!("scan {}: {e}", scan.trace.seq);
                        failed += 1;
                    }
                }
            }
        }
    }
    assert!(
        estimate.len() + failed >= 98,
        "{} poses, {failed} failed",
        estimate.len()
    );
    assert!(failed <= 3, "{failed} scans failed around the gap");
    assert_eq!(lio.imu_errors(), 1, "the gap is reported once");
    let (ape, alignment) = ape_se3_or_origin(&truth, &estimate);
    let ape = ape.expect("an APE");
    eprintln!(
        "APE ({alignment}) over the flight with a 0.3 s IMU gap: rmse {:.4} m, max {:.4} m",
        ape.rmse, ape.max
    );
    assert!(ape.rmse < 0.05, "rmse {} m", ape.rmse);
    let last = ape.per_pair.last().expect("pairs").3;
    assert!(last < 0.05, "final error {last} m: not back on track");
}
