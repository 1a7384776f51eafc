//! The simulator, ingest and LIO cores in lockstep over a simulated flight: the odometry
//! follows the true trajectory.

use aeos_bench::lio_flight::fly_lockstep;
use aeos_sim::scene::SceneKind;

#[test]
fn lio_follows_a_simulated_flight_through_the_road_tunnel() {
    let flight = fly_lockstep(SceneKind::RoadTunnel, 20.0, 8.0, 1).expect("flight");
    let ape = flight.ape.expect("ape");
    eprintln!(
        "road tunnel 20 s at 8 rad/s: {} scans, {} failed, {:.1} m, APE rmse {:.3} m, max {:.3} m",
        flight.estimate.len(),
        flight.failed_scans,
        flight.length_m,
        ape.rmse,
        ape.max
    );
    assert!(
        flight.failed_scans <= 1,
        "{} scans failed",
        flight.failed_scans
    );
    assert!(
        flight.estimate.len() >= 190,
        "{} scans",
        flight.estimate.len()
    );
    assert!(
        ape.rmse < 0.5,
        "APE rmse {} m over {} m",
        ape.rmse,
        flight.length_m
    );
}
