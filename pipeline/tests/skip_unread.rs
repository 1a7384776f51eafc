//! With `skip_unread_stages` a policy that reads no panorama or profile flies without
//! those two stages and gives the same commands and estimates, bit for bit; a policy that
//! reads them is never skipped.

use aeos_controller::{ControllerConfig, Policy};
use aeos_ingest::IngestConfig;
use aeos_lio::odometry::LioConfig;
use aeos_pipeline::{ActiveChainConfig, ClosedLoop, ClosedLoopConfig, Produced, Recorder, Start};
use aeos_sim::{FlightPlan, SimConfig};
use aeos_types::NoClock;

/// Every command (time, speed bits) and estimate (time, position bits) of a flight.
#[derive(Default, PartialEq, Debug)]
struct Flown {
    commands: Vec<(u64, u64)>,
    estimates: Vec<(u64, [u64; 3])>,
    profiles: usize,
}

impl Recorder for Flown {
    fn record(
        &mut self,
        produced: Produced<'_>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        match produced {
            Produced::Command(c) => self
                .commands
                .push((c.time_ns, c.angular_velocity.to_bits())),
            Produced::Odometry(o) => self
                .estimates
                .push((o.time_ns, o.position.map(f64::to_bits))),
            Produced::Profile(_) => self.profiles += 1,
            _ => {}
        }
        Ok(())
    }
}

fn closed_loop(policy: Policy, skip_unread_stages: bool) -> ClosedLoop {
    let plan = FlightPlan {
        scene: Some("building".to_string()),
        seed: 2,
        ..FlightPlan::default()
    };
    let (scene, trajectory) = plan.load().expect("the building");
    let sim = SimConfig {
        initial_rotor_speed: 2.0,
        ..SimConfig::default()
    };
    let config = ClosedLoopConfig {
        ingest: IngestConfig::default(),
        lio: LioConfig::default(),
        active: Some(ActiveChainConfig {
            panorama: aeos_panorama::PanoramaConfig::default(),
            uncertainty: aeos_uncertainty::UncertaintyConfig::default(),
            fov: aeos_uncertainty::SensorFov::of(&sim.sensor),
            controller: ControllerConfig {
                policy,
                warmup_s: 0.5,
                ..ControllerConfig::default()
            },
            skip_unread_stages,
        }),
        sim,
        start: Start::AtRest,
    };
    ClosedLoop::new(scene, trajectory, config).expect("a closed loop")
}

fn fly(closed_loop: &mut ClosedLoop, periods: usize) -> Flown {
    let mut flown = Flown::default();
    let mut command = None;
    for _ in 0..periods {
        let out = closed_loop
            .step(command, &NoClock, &mut flown)
            .expect("a period")
            .expect("the trajectory ended early");
        command = out.command.or(command);
    }
    flown
}

#[test]
fn a_policy_that_reads_neither_flies_the_same_without_the_two_stages() {
    for policy in [Policy::Random, Policy::FixedSlow, Policy::Mpc] {
        let mut every_stage = closed_loop(policy, false);
        let mut skipping = closed_loop(policy, true);
        assert!(!every_stage.active().expect("active stages").skipping());
        assert_eq!(
            skipping.active().expect("active stages").skipping(),
            !policy.uses_solver(),
            "{policy}"
        );
        let (a, b) = (fly(&mut every_stage, 25), fly(&mut skipping, 25));
        assert!(
            a.commands.len() >= 20,
            "{policy}: {} commands",
            a.commands.len()
        );
        assert_eq!(a, b, "{policy}: the flights differ");
        if policy.uses_solver() {
            assert!(skipping.active().expect("active").profile().len > 0);
        } else {
            // Left out: the profile was never sampled.
            assert_eq!(skipping.active().expect("active").profile().len, 0);
        }
    }
}
