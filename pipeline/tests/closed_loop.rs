//! The closed loop joins a trajectory midway with the odometry started from the truth,
//! and stays on it; a reset flies the same flight again, bit for bit.

use aeos_ingest::IngestConfig;
use aeos_lio::odometry::LioConfig;
use aeos_pipeline::{ClosedLoop, ClosedLoopConfig, Produced, Recorder, Start};
use aeos_sim::{FlightPlan, SimConfig};
use aeos_types::NoClock;

/// The estimated positions (time, x, y, z) of a flight.
#[derive(Default)]
struct Positions(Vec<(u64, [f64; 3])>);

impl Recorder for Positions {
    fn record(
        &mut self,
        produced: Produced<'_>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        if let Produced::Odometry(odometry) = produced {
            self.0.push((odometry.time_ns, odometry.position));
        }
        Ok(())
    }
}

fn odometry_only(start: Start) -> ClosedLoop {
    let plan = FlightPlan {
        scene: Some("road-tunnel".to_string()),
        seed: 1,
        ..FlightPlan::default()
    };
    let (scene, trajectory) = plan.load().expect("the road tunnel");
    let config = ClosedLoopConfig {
        sim: SimConfig {
            initial_rotor_speed: 8.0,
            ..SimConfig::default()
        },
        ingest: IngestConfig::default(),
        lio: LioConfig::default(),
        active: None,
        start,
    };
    ClosedLoop::new(scene, trajectory, config).expect("a closed loop")
}

fn fly(closed_loop: &mut ClosedLoop, periods: usize) -> Positions {
    let mut positions = Positions::default();
    for _ in 0..periods {
        let stepped = closed_loop
            .step(Some(8.0), &NoClock, &mut positions)
            .expect("a period");
        assert!(stepped.is_some(), "the trajectory ended early");
    }
    positions
}

#[test]
fn a_flight_joined_midway_starts_at_the_truth_and_stays_on_it() {
    let start_ns = aeos_sim::START_NS + 20_030_000_000;
    let mut closed_loop = odometry_only(Start::FromTruth { at_ns: start_ns });
    // Joined at the next whole scan period after the time asked for.
    assert_eq!(closed_loop.time_ns(), aeos_sim::START_NS + 20_100_000_000);
    let truth_at_start = closed_loop.true_state_at(closed_loop.time_ns()).pose;
    assert!(
        truth_at_start.translation.length() > 10.0,
        "not at the start"
    );
    let positions = fly(&mut closed_loop, 30);
    assert!(positions.0.len() >= 28, "{} estimates", positions.0.len());
    let mut worst: f64 = 0.0;
    for (time_ns, position) in &positions.0 {
        let truth = closed_loop.true_state_at(*time_ns).pose.translation;
        let error = (glam::DVec3::from(*position) - truth).length();
        worst = worst.max(error);
    }
    eprintln!(
        "{} estimates, worst position error {worst:.4} m",
        positions.0.len()
    );
    assert!(worst < 0.1, "the estimate left the truth by {worst} m");
}

#[test]
fn a_reset_flies_the_same_flight_again() {
    let mut closed_loop = odometry_only(Start::AtRest);
    let first = fly(&mut closed_loop, 15);
    closed_loop.reset(Start::AtRest).expect("a reset");
    let again = fly(&mut closed_loop, 15);
    assert!(!first.0.is_empty());
    let bits = |p: &Positions| -> Vec<(u64, [u64; 3])> {
        p.0.iter().map(|(t, x)| (*t, x.map(f64::to_bits))).collect()
    };
    assert_eq!(bits(&first), bits(&again));
}
