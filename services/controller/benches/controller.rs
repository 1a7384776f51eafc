//! Controller benchmark, single-threaded: the int8 dot-product kernels side by side on the
//! cost map's two int8 layers, the cost-map network (f32 reference and compact
//! int8), the MPC solve alone (warm-started, closed loop), and the whole controller step
//! with the aeos policy; p50/p99/max in microseconds.
//!
//! Run: `cargo bench -p aeos-controller --bench controller`

use aeos_controller::{
    Controller, ControllerConfig, ControllerInputs, DotKernel, LearnedCost, MpcConfig, MpcProblem,
    MpcSolver, NetworkInput, NeuralCostMap, SplitMix64, UncertaintyCost, UncertaintyScale,
};
use aeos_testkit::Percentiles;
use aeos_types::{MotorCommand, Odometry, Panorama, UncertaintyProfile};
use bytemuck::Zeroable;
use std::f64::consts::TAU;
use std::hint::black_box;
use std::time::Instant;

const NETWORK_RUNS: usize = 2_000;
const STEPS: usize = 20_000;

fn report(name: &str, us: Vec<f64>) {
    let s = Percentiles::from_us(us).us();
    println!(
        "{name:<34} p50 {:>8.2} us  p99 {:>8.2} us  max {:>8.2} us  ({} runs)",
        s.p50, s.p99, s.max, s.count
    );
}

/// A smooth 72-sample profile (1 + a few harmonics), as the uncertainty stage produces.
fn profile(rng: &mut SplitMix64, time: f64) -> UncertaintyProfile {
    let mut p = UncertaintyProfile::zeroed();
    p.len = 72;
    p.delta_theta = TAU / 72.0;
    for (s, v) in p.values[..72].iter_mut().enumerate() {
        let a = s as f64 * p.delta_theta;
        *v = 1.0
            + 0.4 * (a + 0.3 * time).cos()
            + 0.2 * (3.0 * a - time).cos()
            + 0.02 * rng.uniform();
    }
    p
}

fn random_input(rng: &mut SplitMix64) -> NetworkInput {
    let mut input = NetworkInput::default();
    for d in input.depth.iter_mut() {
        *d = rng.uniform() as f32;
    }
    for s in input.state.iter_mut() {
        *s = rng.range(-1.0, 1.0) as f32;
    }
    input
}

fn main() {
    let mut rng = SplitMix64::new(42);
    let network = NeuralCostMap::seeded(1);
    let compact = network.compact();
    println!(
        "controller bench: compact kernel {:?}, {} bytes (f32 {} bytes)",
        compact.kernel(),
        compact.size_bytes(),
        aeos_controller::weights::file_len()
    );

    kernels_side_by_side(&mut rng);

    let inputs: Vec<NetworkInput> = (0..16).map(|_| random_input(&mut rng)).collect();
    for (name, compact_path) in [("mlp f32", false), ("mlp compact int8", true)] {
        let runs = if compact_path {
            10 * NETWORK_RUNS
        } else {
            NETWORK_RUNS
        };
        let mut us = Vec::with_capacity(runs);
        for i in 0..runs {
            let input = &inputs[i % inputs.len()];
            let t = Instant::now();
            let out = if compact_path {
                compact.infer(black_box(input))
            } else {
                network.infer(black_box(input))
            };
            us.push(t.elapsed().as_secs_f64() * 1e6);
            black_box(out);
        }
        report(name, us);
    }

    // MPC alone, in closed loop so that warm starts are what the controller sees.
    let config = MpcConfig::default();
    let mut solver = MpcSolver::new(config);
    let mut cost = UncertaintyCost::new(config.kink_smoothing).expect("valid smoothing");
    let learned = LearnedCost {
        q_theta: 2.0,
        q_omega: 0.5,
        q_theta_lin: -3.0,
        q_omega_lin: -1.0,
    };
    let (mut theta, mut omega_prev, mut iterations) = (0.0, None, 0u64);
    let mut us = Vec::with_capacity(STEPS);
    for step in 0..STEPS {
        let p = profile(&mut rng, step as f64 * 0.1);
        cost.rebuild(&p, UncertaintyScale::Mean)
            .expect("valid profile");
        let problem = MpcProblem {
            theta,
            omega_prev,
            uncertainty: Some(&cost),
            learned,
        };
        let t = Instant::now();
        let r = solver.solve(black_box(&problem));
        us.push(t.elapsed().as_secs_f64() * 1e6);
        iterations += r.iterations as u64;
        let command = solver.solution()[0];
        theta += command * config.dt;
        omega_prev = Some(command);
    }
    report("mpc solve (T=10, warm)", us);
    println!(
        "  mean Newton steps per solve {:.2}",
        iterations as f64 / STEPS as f64
    );

    // The whole step: profile -> C_unc, panorama -> network -> C_nn, solve, command.
    let config = ControllerConfig {
        policy: aeos_controller::Policy::Aeos,
        warmup_s: 0.0,
        ..ControllerConfig::default()
    };
    let controller = Controller::new(config.clone(), NeuralCostMap::seeded(1)).expect("config");
    whole_step(controller, &mut rng, "controller step (aeos, compact)");
    // The shipped weights: the trained cost changes the solve's work, not the network's.
    let shipped = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/aeos-cost-map.nc8"
    );
    match aeos_controller::LoadedWeights::load(
        shipped.as_ref(),
        aeos_controller::Inference::Compact,
    ) {
        Ok(loaded) => {
            let controller = Controller::with_weights(config, loaded.weights).expect("config");
            whole_step(controller, &mut rng, "controller step (aeos, shipped)");
        }
        Err(e) => println!("controller step (aeos, shipped): not run, {e}"),
    }
}

/// Layer 1 (3200 depth inputs x 256) and layer 2 (256 x 256) of the compact network with
/// every kernel this CPU has, the kernels taking turns run by run.
fn kernels_side_by_side(rng: &mut SplitMix64) {
    let block = aeos_controller::DOT_ROW_BLOCK;
    let shapes = [(aeos_controller::DEPTH_INPUTS, 256usize), (256, 256)];
    let layers: Vec<(Vec<u8>, Vec<i8>)> = shapes
        .iter()
        .map(|&(n, rows)| {
            let x = (0..n).map(|_| rng.next_u64() as u8).collect();
            let w = (0..n * rows).map(|_| rng.next_u64() as i8).collect();
            (x, w)
        })
        .collect();
    let lengths: Vec<usize> = shapes.iter().map(|s| s.0).collect();
    let kernels: Vec<DotKernel> = DotKernel::usable(aeos_isa::Isa::detect(), &lengths).collect();
    let mut us = vec![Vec::with_capacity(5 * NETWORK_RUNS); kernels.len()];
    for _ in 0..5 * NETWORK_RUNS {
        for (k, kernel) in kernels.iter().enumerate() {
            let t = Instant::now();
            for (x, w) in &layers {
                for rows in w.chunks_exact(block * x.len()) {
                    black_box(kernel.dot_rows(black_box(x), rows));
                }
            }
            us[k].push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    for (kernel, us) in kernels.iter().zip(us) {
        report(&format!("int8 layers 1+2, {kernel:?}"), us);
    }
}

fn whole_step(mut controller: Controller, rng: &mut SplitMix64, label: &str) {
    let mut odometry = Odometry::zeroed();
    odometry.orientation = [0.0, 0.0, 0.0, 1.0];
    odometry.velocity = [2.0, 0.1, 0.0];
    for i in 0..6 {
        odometry.covariance[i * 7] = 1e-3;
    }
    let mut panorama: Box<Panorama> = bytemuck::zeroed_box();
    for d in panorama.depth_lo.iter_mut() {
        *d = rng.range(0.0, 45.0) as f32;
    }
    let profiles: Vec<UncertaintyProfile> = (0..64).map(|i| profile(rng, i as f64 * 0.1)).collect();
    let mut out = MotorCommand::zeroed();
    let mut angle = 0.0;
    let mut us = Vec::with_capacity(STEPS);
    let mut newton_steps = Vec::with_capacity(STEPS);
    for step in 0..STEPS {
        let inputs = ControllerInputs {
            odometry: &odometry,
            profile: Some(&profiles[step % profiles.len()]),
            panorama: Some(&panorama),
            rotor_angle: angle,
            time_ns: step as u64 * 100_000_000,
        };
        let t = Instant::now();
        let r = controller.step(black_box(&inputs), &mut out);
        us.push(t.elapsed().as_secs_f64() * 1e6);
        let r = black_box(r.expect("valid inputs"));
        newton_steps.push(r.solve.map_or(0, |s| s.iterations));
        angle += out.angular_velocity * 0.1;
        // The panorama changes a little every frame.
        let i = step % panorama.depth_lo.len();
        panorama.depth_lo[i] = rng.range(0.0, 45.0) as f32;
    }
    report(label, us);
    newton_steps.sort_unstable();
    println!(
        "  Newton steps per solve: mean {:.2}, p99 {}, max {}",
        newton_steps.iter().map(|&n| f64::from(n)).sum::<f64>() / STEPS as f64,
        newton_steps[STEPS * 99 / 100],
        newton_steps[STEPS - 1]
    );
}
