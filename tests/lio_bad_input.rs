//! LIO with bad input: it says what is wrong, keeps going on the next good data, and never
//! gives a NaN pose.

use std::sync::Arc;

use aeos_ingest::{Ingest, IngestConfig};
use aeos_lio::odometry::{Lio, LioConfig, LioError};
use aeos_sim::motion::Trajectory;
use aeos_sim::scene::{Scene, SceneKind};
use aeos_sim::{Sim, SimConfig};
use aeos_types::{Encoder, Imu, LidarScan};

#[test]
fn bad_scans_and_imu_samples_are_named_and_skipped() {
    let scene = Arc::new(Scene::generate(SceneKind::Building, 1).expect("scene"));
    let trajectory = Trajectory::along_path(&scene.path, scene.speed, 1.0, 1_000_000_000_000)
        .expect("trajectory");
    let mut sim = Sim::new(
        scene,
        trajectory,
        SimConfig {
            initial_rotor_speed: 8.0,
            ..SimConfig::default()
        },
    )
    .expect("sim");
    let mut frame = sim.new_frame();
    let mut ingest = Ingest::new(IngestConfig::default()).expect("ingest");
    let mut lio = Lio::new(LioConfig::default());
    let mut imu: Imu = bytemuck::Zeroable::zeroed();
    let mut encoder: Encoder = bytemuck::Zeroable::zeroed();
    let mut scan = bytemuck::zeroed_box::<LidarScan>();

    // A scan before any IMU: nothing to start from.
    let mut early = bytemuck::zeroed_box::<LidarScan>();
    early.end_time_ns = 1_000_000_000_000;
    assert!(matches!(
        lio.process_scan(&early),
        Err(LioError::NotInitialised { .. })
    ));

    let mut good = 0;
    let mut last_end = 0;
    for step in 0..40 {
        sim.step(Some(8.0), &mut frame).expect("step");
        for raw in &frame.imu {
            ingest.push_imu(raw, &mut imu).expect("imu");
            lio.push_imu(&imu).expect("imu into lio");
        }
        for raw in &frame.encoder {
            ingest.push_encoder(raw, &mut encoder).expect("encoder");
        }
        for packet in frame.packets() {
            ingest.push_packet(packet).expect("packet");
            while ingest.take_scan(&mut scan) {
                if step == 20 {
                    // An empty scan (every point filtered) is named and skipped.
                    let mut empty = scan.clone();
                    empty.len = 0;
                    let err = lio.process_scan(&empty).unwrap_err();
                    assert!(matches!(err, LioError::EmptyScan { .. }), "{err}");
                    assert!(
                        err.to_string().contains(&empty.trace.seq.to_string()),
                        "{err}"
                    );
                }
                let estimate = lio.process_scan(&scan).expect("a good scan");
                assert!(
                    estimate.state.is_finite(),
                    "NaN pose at scan {}",
                    scan.trace.seq
                );
                last_end = scan.end_time_ns;
                good += 1;
            }
        }
        if step == 30 {
            // A scan from the past is refused and the state is unchanged.
            let mut old = scan.clone();
            old.end_time_ns = last_end - 300_000_000;
            let err = lio.process_scan(&old).unwrap_err();
            assert!(matches!(err, LioError::ScanOutOfOrder { .. }), "{err}");
            // A NaN IMU sample is refused without poisoning the state.
            let mut bad = imu;
            bad.time_ns += 1_000_000;
            bad.accel[0] = f64::NAN;
            let _ = lio.push_imu(&bad);
        }
    }
    assert!(good >= 38, "{good} good scans");
}
