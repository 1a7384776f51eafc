use super::fixtures;
use crate::{
    Controller, ControllerConfig, ControllerError, ControllerInputs, Inference, MissingInput,
    NeuralCostMap, Policy, SplitMix64,
};
use aeos_types::{MotorCommand, Odometry, Panorama, PolicyId, UncertaintyProfile};
use bytemuck::Zeroable;

struct World {
    odometry: Odometry,
    profile: UncertaintyProfile,
    panorama: Box<Panorama>,
}

fn world(seed: u64) -> World {
    let mut rng = SplitMix64::new(seed);
    let mut odometry = Odometry::zeroed();
    odometry.orientation = [0.0, 0.0, 0.0, 1.0];
    odometry.velocity = [1.5, 0.2, 0.0];
    for i in 0..6 {
        odometry.covariance[i * 7] = 1e-3;
    }
    let mut panorama: Box<Panorama> = bytemuck::zeroed_box();
    for d in panorama.depth_lo.iter_mut() {
        *d = rng.range(0.0, 50.0) as f32;
    }
    World {
        odometry,
        profile: fixtures::profile(&mut rng, 72),
        panorama,
    }
}

/// A controller without the warm-up, so that the policy runs from the first step.
fn controller(policy: Policy) -> Controller {
    let config = ControllerConfig {
        policy,
        warmup_s: 0.0,
        ..ControllerConfig::default()
    };
    Controller::new(config, NeuralCostMap::seeded(1)).unwrap()
}

fn inputs<'a>(w: &'a World, profile: bool, panorama: bool, angle: f64) -> ControllerInputs<'a> {
    ControllerInputs {
        odometry: &w.odometry,
        profile: profile.then_some(&w.profile),
        panorama: panorama.then_some(&*w.panorama),
        rotor_angle: angle,
        time_ns: 5_000,
    }
}

#[test]
fn every_policy_commands_within_bounds_and_names_itself() {
    let w = world(1);
    for policy in Policy::ALL {
        let mut c = controller(policy);
        let mut out = MotorCommand::zeroed();
        let mut angle = 0.3;
        let mut commands = Vec::new();
        for _ in 0..20 {
            let report = c.step(&inputs(&w, true, true, angle), &mut out).unwrap();
            assert_eq!(report.applied, policy);
            assert_eq!(out.policy, policy.id() as u32);
            assert_eq!(out.time_ns, 5_000);
            assert!(out.angular_velocity.abs() <= 8.0);
            assert_eq!(report.solve.is_some(), policy.uses_solver());
            if let Some(solve) = report.solve {
                assert!(solve.converged, "{policy}: {solve:?}");
            }
            assert_eq!(report.learned.is_some(), policy.uses_network());
            commands.push(out.angular_velocity);
            angle += out.angular_velocity * 0.1;
        }
        match policy {
            Policy::FixedSlow => assert!(commands.iter().all(|&v| v == 1.0)),
            Policy::FixedFast => assert!(commands.iter().all(|&v| v == 8.0)),
            Policy::Random => assert!(commands.windows(2).all(|p| p[0] != p[1])),
            _ => {}
        }
    }
}

#[test]
fn random_policy_is_deterministic_per_seed() {
    let w = world(2);
    let run = || {
        let mut c = controller(Policy::Random);
        let mut out = MotorCommand::zeroed();
        (0..10)
            .map(|_| {
                c.step(&inputs(&w, false, false, 0.0), &mut out).unwrap();
                out.angular_velocity
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn missing_inputs_fall_back_and_are_reported() {
    let w = world(3);
    let mut c = controller(Policy::Aeos);
    let mut out = MotorCommand::zeroed();
    let report = c.step(&inputs(&w, false, true, 0.0), &mut out).unwrap();
    assert_eq!(report.missing, Some(MissingInput::UncertaintyProfile));
    assert_eq!(report.applied, Policy::FixedFast);
    assert_eq!(
        (out.angular_velocity, out.policy),
        (8.0, PolicyId::FixedFast as u32)
    );
    let report = c.step(&inputs(&w, true, false, 0.0), &mut out).unwrap();
    assert_eq!(report.missing, Some(MissingInput::Panorama));
    let report = c.step(&inputs(&w, true, true, 0.0), &mut out).unwrap();
    assert_eq!((report.missing, report.applied), (None, Policy::Aeos));
    assert_eq!(out.policy, PolicyId::Aeos as u32);
    // The MPC baseline needs no panorama.
    let mut mpc = controller(Policy::Mpc);
    let report = mpc.step(&inputs(&w, true, false, 0.0), &mut out).unwrap();
    assert_eq!((report.missing, report.applied), (None, Policy::Mpc));
}

#[test]
fn the_fallback_runs_through_the_warm_up_then_the_policy() {
    let w = world(6);
    let mut c = Controller::new(ControllerConfig::default(), NeuralCostMap::seeded(1)).unwrap();
    assert_eq!(c.config().warmup_s, 1.0);
    let mut out = MotorCommand::zeroed();
    let at = |time_ns: u64| ControllerInputs {
        time_ns,
        ..inputs(&w, true, true, 0.0)
    };
    for (time_ns, applied) in [
        (2_000_000_000, Policy::FixedFast),
        (2_900_000_000, Policy::FixedFast),
        (3_000_000_000, Policy::Mpc),
        (3_100_000_000, Policy::Mpc),
    ] {
        let report = c.step(&at(time_ns), &mut out).unwrap();
        assert_eq!(
            (report.missing, report.applied),
            (None, applied),
            "{time_ns}"
        );
    }
    let config = ControllerConfig {
        policy: Policy::FixedSlow,
        ..ControllerConfig::default()
    };
    let mut slow = Controller::new(config, NeuralCostMap::seeded(1)).unwrap();
    let report = slow.step(&at(2_000_000_000), &mut out).unwrap();
    assert_eq!(
        report.applied,
        Policy::FixedSlow,
        "no warm-up for fixed rates"
    );
}

#[test]
fn bad_inputs_are_errors_that_leave_the_command_untouched() {
    let mut w = world(4);
    let mut c = controller(Policy::Aeos);
    let mut out = MotorCommand::zeroed();
    out.angular_velocity = 3.25;
    w.profile.values[5] = f64::NAN;
    let err = c.step(&inputs(&w, true, true, 0.0), &mut out).unwrap_err();
    assert!(
        matches!(err, ControllerError::Profile(_)) && err.to_string().contains("values[5]"),
        "{err}"
    );
    assert_eq!(out.angular_velocity, 3.25);
    w.profile.values[5] = 1.0;
    let err = c
        .step(&inputs(&w, true, true, f64::NAN), &mut out)
        .unwrap_err();
    assert!(err.to_string().contains("rotor_angle"), "{err}");
    w.odometry.covariance[28] = f64::NAN;
    let err = c.step(&inputs(&w, true, true, 0.0), &mut out).unwrap_err();
    assert!(err.to_string().contains("covariance"), "{err}");
    assert_eq!(out.angular_velocity, 3.25);
}

#[test]
fn compact_and_f32_inference_agree_on_the_command() {
    let w = world(5);
    let mut commands = Vec::new();
    for inference in [Inference::Compact, Inference::F32] {
        let config = ControllerConfig {
            policy: Policy::Aeos,
            inference,
            warmup_s: 0.0,
            ..ControllerConfig::default()
        };
        let mut c = Controller::new(config, NeuralCostMap::seeded(1)).unwrap();
        let mut out = MotorCommand::zeroed();
        let report = c.step(&inputs(&w, true, true, 0.7), &mut out).unwrap();
        commands.push((out.angular_velocity, report.learned.unwrap()));
    }
    let ((a, la), (b, lb)) = (commands[0], commands[1]);
    assert!(
        (la.q_theta / lb.q_theta - 1.0).abs() < 0.05,
        "{la:?} {lb:?}"
    );
    assert!((a - b).abs() < 0.5, "{a} vs {b}");
}

#[test]
fn configuration_problems_are_refused() {
    let config = ControllerConfig {
        mpc: crate::MpcConfig {
            horizon: 51,
            ..Default::default()
        },
        ..ControllerConfig::default()
    };
    let err = Controller::new(config, NeuralCostMap::seeded(1))
        .err()
        .unwrap();
    assert!(err.to_string().contains("mpc.horizon 51"), "{err}");
}

#[test]
fn refused_weights_fly_the_fallback_policy_and_say_why() {
    for policy in [Policy::Aeos, Policy::NnOnly] {
        let config = ControllerConfig {
            policy,
            weights: Some("/nonexistent/cost_map.bin".into()),
            ..ControllerConfig::default()
        };
        let c = Controller::from_config(config).unwrap();
        assert_eq!(c.config().policy, Policy::FixedFast);
        let problem = c.weights_problem().unwrap();
        assert!(problem.contains("/nonexistent/cost_map.bin"), "{problem}");
    }
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = NeuralCostMap::seeded(2).to_bytes();
    bytes[52..56].copy_from_slice(&9u32.to_le_bytes());
    let layout = dir.path().join("layout.ncm");
    std::fs::write(&layout, &bytes).unwrap();
    let c = Controller::from_config(ControllerConfig {
        policy: Policy::Aeos,
        fallback_policy: Policy::FixedSlow,
        weights: Some(layout),
        ..ControllerConfig::default()
    })
    .unwrap();
    assert_eq!(c.config().policy, Policy::FixedSlow);
    assert!(
        c.weights_problem()
            .unwrap()
            .contains("feature layout version 9"),
        "{:?}",
        c.weights_problem()
    );
    // A policy without the network reads no weights.
    let c = Controller::from_config(ControllerConfig {
        weights: Some("/nonexistent/cost_map.bin".into()),
        ..ControllerConfig::default()
    })
    .unwrap();
    assert_eq!(
        (c.config().policy, c.weights_problem()),
        (Policy::Mpc, None)
    );
}

#[test]
fn the_compact_file_flies_what_quantising_the_reference_gives() {
    let dir = tempfile::tempdir().unwrap();
    let network = NeuralCostMap::seeded(5);
    let compact = dir.path().join("w.nc8");
    network
        .compact()
        .save_with_provenance(&compact, "{\"steps\": 1}")
        .unwrap();
    let (loaded, provenance) = crate::CompactCostMap::load_with_provenance(&compact).unwrap();
    assert_eq!(loaded, network.compact());
    assert_eq!(provenance, "{\"steps\": 1}");
    let config = |inference| ControllerConfig {
        policy: Policy::Aeos,
        weights: Some(compact.clone()),
        inference,
        ..ControllerConfig::default()
    };
    let c = Controller::from_config(config(Inference::Compact)).unwrap();
    assert_eq!(c.weights_problem(), None);
    assert!(c.network().is_none());
    let c = Controller::from_config(config(Inference::F32)).unwrap();
    assert!(
        c.weights_problem()
            .unwrap()
            .contains("needs the f32 reference"),
        "{:?}",
        c.weights_problem()
    );

    let mut bytes = network.compact().to_file_bytes("");
    bytes[40] = 0x80;
    let bad = dir.path().join("bad.nc8");
    std::fs::write(&bad, &bytes).unwrap();
    let err = crate::CompactCostMap::load(&bad).unwrap_err().to_string();
    assert!(err.contains("-128") && err.contains("bad.nc8"), "{err}");
    bytes.truncate(bytes.len() - 1);
    std::fs::write(&bad, &bytes).unwrap();
    let err = crate::CompactCostMap::load(&bad).unwrap_err().to_string();
    assert!(err.contains("truncated"), "{err}");
}

#[test]
fn settings_that_hang_the_solver_are_refused() {
    let hang = crate::MpcConfig {
        max_iterations: u32::MAX,
        tolerance: 1e-300,
        ..Default::default()
    };
    assert!(hang
        .problem()
        .is_some_and(|p| p.contains("mpc.tolerance 1e-300")));
    let endless = crate::MpcConfig {
        max_iterations: u32::MAX,
        ..Default::default()
    };
    assert!(endless
        .problem()
        .is_some_and(|p| p.contains("mpc.max_iterations 4294967295")));
}

#[test]
fn an_endless_weights_file_is_refused_without_being_read_whole() {
    // The old reader read /dev/zero until memory ran out (4.2 GB on the machine).
    let err = NeuralCostMap::load("/dev/zero").unwrap_err();
    assert!(err.to_string().contains("/dev/zero"), "{err}");
    let err = crate::CompactCostMap::load("/dev/zero").unwrap_err();
    assert!(err.to_string().contains("/dev/zero"), "{err}");
}
