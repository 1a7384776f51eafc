//! The simulator as a whole: deterministic scans, per-point time and rotor angle order,
//! and clear errors for flights that leave the map or pass through walls.

use std::sync::Arc;

use aeos_sim::motion::{Trajectory, Waypoint};
use aeos_sim::scene::{Scene, SceneKind};
use aeos_sim::{Sim, SimConfig, SimError};
use glam::DVec3;

const START: u64 = 1_000_000_000_000;

fn flight(kind: SceneKind, seed: u64, config: SimConfig) -> Sim {
    let scene = Arc::new(Scene::generate(kind, seed).expect("scene"));
    let trajectory =
        Trajectory::along_path(&scene.path, scene.speed, 1.0, START).expect("trajectory");
    Sim::new(scene, trajectory, config).expect("sim")
}

fn scan_bytes(sim: &mut Sim, scans: usize) -> Vec<u8> {
    let mut frame = sim.new_frame();
    let mut bytes = Vec::new();
    for _ in 0..scans {
        assert!(sim.step(Some(8.0), &mut frame).expect("step"));
        for packet in frame.packets() {
            bytes.extend_from_slice(bytemuck::bytes_of(packet));
        }
        for imu in &frame.imu {
            bytes.extend_from_slice(bytemuck::bytes_of(imu));
        }
    }
    bytes
}

#[test]
fn same_seed_same_scene_same_scan_bit_for_bit() {
    let a = scan_bytes(
        &mut flight(
            SceneKind::Cave,
            3,
            SimConfig {
                seed: 3,
                ..SimConfig::default()
            },
        ),
        5,
    );
    let b = scan_bytes(
        &mut flight(
            SceneKind::Cave,
            3,
            SimConfig {
                seed: 3,
                ..SimConfig::default()
            },
        ),
        5,
    );
    assert!(a == b, "two runs with one seed differ");
    let parallel = scan_bytes(
        &mut flight(
            SceneKind::Cave,
            3,
            SimConfig {
                seed: 3,
                parallel: true,
                ..SimConfig::default()
            },
        ),
        5,
    );
    assert!(a == parallel, "casting on several threads changes the scan");
    let other = scan_bytes(
        &mut flight(
            SceneKind::Cave,
            4,
            SimConfig {
                seed: 4,
                ..SimConfig::default()
            },
        ),
        5,
    );
    assert!(a != other, "another seed gives the same data");
}

#[test]
fn point_times_and_rotor_angles_increase_within_a_scan() {
    let mut sim = flight(
        SceneKind::RoadTunnel,
        1,
        SimConfig {
            initial_rotor_speed: 8.0,
            ..SimConfig::default()
        },
    );
    let mut frame = sim.new_frame();
    for _ in 0..10 {
        sim.step(Some(8.0), &mut frame).expect("step");
    }
    for _ in 0..3 {
        let start = sim.time_ns();
        sim.step(Some(8.0), &mut frame).expect("step");
        let mut last_t = None;
        let mut last_angle = f64::NEG_INFINITY;
        let mut points = 0;
        for packet in frame.packets() {
            for p in packet.points() {
                let t = packet.time_ns + p.offset_ns as u64;
                assert!(
                    t >= start && t < frame.end_ns,
                    "point time {t} outside its scan"
                );
                if let Some(previous) = last_t {
                    assert!(t > previous, "point times go back: {previous} -> {t}");
                }
                let angle = sim.rotor_angle_at(t);
                assert!(angle >= last_angle, "rotor angle goes back at {t}");
                last_t = Some(t);
                last_angle = angle;
                points += 1;
            }
        }
        assert_eq!(points, 20_000, "200,000 points/s for 0.1 s");
        // At 8 rad/s the rotor turns 0.8 rad during the scan.
        let turned = sim.rotor_angle_at(frame.end_ns - 1) - sim.rotor_angle_at(start);
        assert!((turned - 0.8).abs() < 1e-3, "{turned}");
        assert_eq!(frame.imu.len(), 20);
        assert_eq!(frame.encoder.len(), 40);
    }
}

#[test]
fn a_tunnel_scan_sees_its_walls_at_the_right_distance() {
    // The short tunnel is 12 m wide: every return comes from within its box section.
    let mut sim = flight(SceneKind::RoadTunnel, 1, SimConfig::default());
    let mut frame = sim.new_frame();
    sim.step(Some(8.0), &mut frame).expect("step");
    let mut returns = 0;
    for packet in frame.packets() {
        for p in packet.points() {
            let range = (p.x * p.x + p.y * p.y + p.z * p.z).sqrt();
            if range > 0.0 {
                returns += 1;
                assert!((0.1..=40.1).contains(&range), "{range}");
            }
        }
    }
    assert!(returns > 15_000, "{returns} returns of 20,000");
}

#[test]
fn a_flight_that_leaves_the_map_or_crosses_a_wall_is_refused() {
    let scene = Arc::new(Scene::generate(SceneKind::RoadTunnel, 1).expect("scene"));
    let wp = |t: f64, p: DVec3| Waypoint {
        time_ns: START + (t * 1e9) as u64,
        position: p,
        yaw: 0.0,
    };
    let out_of_map = Trajectory::from_waypoints(&[
        wp(0.0, DVec3::new(5.0, 0.0, 0.0)),
        wp(10.0, DVec3::new(5.0, 0.0, 500.0)),
    ])
    .expect("trajectory");
    match Sim::new(scene.clone(), out_of_map, SimConfig::default()) {
        Err(e @ SimError::ThroughSurface { .. }) | Err(e @ SimError::LeavesMap { .. }) => {
            assert!(e.to_string().contains("road-tunnel"), "{e}")
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("a flight through the ceiling was accepted"),
    }
    let far_away = Trajectory::from_waypoints(&[
        wp(0.0, DVec3::new(5_000.0, 0.0, 0.0)),
        wp(10.0, DVec3::new(5_010.0, 0.0, 0.0)),
    ])
    .expect("trajectory");
    let err = Sim::new(scene, far_away, SimConfig::default())
        .err()
        .expect("refused");
    assert!(matches!(err, SimError::LeavesMap { .. }), "{err}");
    assert!(err.to_string().contains("leaves the map"), "{err}");
}

#[test]
fn a_nan_waypoint_is_refused_before_any_flight() {
    let wp = |t: f64, p: DVec3| Waypoint {
        time_ns: START + (t * 1e9) as u64,
        position: p,
        yaw: 0.0,
    };
    let err = Trajectory::from_waypoints(&[
        wp(0.0, DVec3::ZERO),
        wp(1.0, DVec3::new(f64::NAN, 0.0, 0.0)),
    ])
    .expect_err("refused");
    assert!(err.to_string().contains('1'), "names the waypoint: {err}");
}

#[test]
fn every_scene_generates_with_a_free_flight_of_the_papers_length() {
    for kind in SceneKind::ALL {
        let scene = Scene::generate(kind, 1).unwrap_or_else(|e| panic!("{}: {e}", kind.name()));
        let (length, speed) = kind.paper_flight();
        assert!(
            (scene.path_length() - length).abs() < 1.0,
            "{}: {}",
            kind.name(),
            scene.path_length()
        );
        assert_eq!(scene.speed, speed);
        let trajectory =
            Trajectory::along_path(&scene.path, scene.speed, 1.0, START).expect("trajectory");
        Sim::new(Arc::new(scene), trajectory, SimConfig::default())
            .unwrap_or_else(|e| panic!("{}: {e}", kind.name()));
    }
}

#[test]
fn a_flight_through_a_real_room_scan_sees_its_walls() {
    let map = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/maps/room_scan1.pcd");
    if !map.exists() {
        eprintln!("SKIPPED: {} is absent", map.display());
        return;
    }
    let mut points = aeos_sim::import::read_map(&map).expect("read the room scan");
    points.points = aeos_sim::import::voxel_downsample(&points.points, 0.1);
    // The scan was taken from the origin: fly a 1 m circle around it.
    let waypoints: Vec<Waypoint> = (0..=20)
        .map(|i| {
            let a = i as f64 / 20.0 * std::f64::consts::TAU;
            Waypoint {
                time_ns: START + i * 500_000_000,
                position: DVec3::new(a.cos() - 1.0, a.sin(), 0.0),
                yaw: a,
            }
        })
        .collect();
    let path: Vec<DVec3> = waypoints.iter().map(|w| w.position).collect();
    let scene = Scene::from_point_map("room_scan1", &points, path, 0.6).expect("scene");
    let trajectory = Trajectory::from_waypoints(&waypoints).expect("trajectory");
    let mut sim = Sim::new(Arc::new(scene), trajectory, SimConfig::default()).expect("sim");
    let mut frame = sim.new_frame();
    let mut returns = 0;
    let mut total = 0;
    for _ in 0..10 {
        sim.step(Some(8.0), &mut frame).expect("step");
        for packet in frame.packets() {
            for p in packet.points() {
                total += 1;
                let range = (p.x * p.x + p.y * p.y + p.z * p.z).sqrt();
                if range > 0.0 {
                    returns += 1;
                    assert!(range < 32.0, "the room is at most 29 m across: {range}");
                }
            }
        }
    }
    eprintln!("room_scan1: {returns} returns of {total}");
    assert!(returns as f64 > 0.8 * total as f64, "{returns} of {total}");
}

#[test]
fn a_real_uav_flight_is_flown_as_a_motion_profile_through_a_generated_cave() {
    let log = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/trajectories/ctu_bull_rock_cave_0_front.txt");
    if !log.exists() {
        eprintln!("SKIPPED: {} is absent", log.display());
        return;
    }
    let logged =
        Trajectory::from_tum(&aeos_sim::motion::read_tum(&log).expect("read")).expect("trajectory");
    let scene = Scene::generate(SceneKind::Cave, 1).expect("scene");
    let flight =
        aeos_sim::motion::follow_speed_profile(&logged, &scene.path, START, 0.5).expect("profile");
    // Over the first minute the flight covers the logged distance (within the sampling).
    let minute = 60_000_000_000;
    let distance = |t: &Trajectory, from: u64| {
        (0..600u64)
            .map(|k| {
                (t.pose_at(from + (k + 1) * minute / 600).translation
                    - t.pose_at(from + k * minute / 600).translation)
                    .length()
            })
            .sum::<f64>()
    };
    let (flown, logged_m) = (
        distance(&flight, START),
        distance(&logged, logged.start_ns()),
    );
    eprintln!("first minute: flown {flown:.2} m, logged {logged_m:.2} m");
    assert!(
        (flown - logged_m).abs() < 0.03 * logged_m + 0.5,
        "flown {flown} vs logged {logged_m}"
    );
    Sim::new(Arc::new(scene), flight, SimConfig::default()).expect("the profile stays in the cave");
}
