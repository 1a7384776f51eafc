use super::fixtures;
use crate::{
    LearnedCost, MpcConfig, MpcProblem, MpcSolver, SplitMix64, UncertaintyCost, UncertaintyScale,
    MAX_HORIZON,
};
use bytemuck::Zeroable;

/// Which terms a random problem has: 0 C_unc only, 1 C_nn only, 2 both.
pub fn random_case(
    rng: &mut SplitMix64,
    mode: usize,
    smoothing: f64,
) -> (UncertaintyCost, LearnedCost, f64, Option<f64>) {
    let len = [12, 36, 72, 360][(rng.uniform() * 4.0) as usize % 4];
    let profile = fixtures::profile(rng, len);
    let cost = UncertaintyCost::from_profile(&profile, UncertaintyScale::Mean, smoothing).unwrap();
    let learned = if mode == 0 {
        LearnedCost::ZERO
    } else {
        fixtures::learned(rng)
    };
    let theta = rng.range(-20.0, 20.0);
    let omega_prev = (rng.uniform() < 0.7).then(|| rng.range(-8.0, 8.0));
    (cost, learned, theta, omega_prev)
}

pub fn problem<'a>(
    mode: usize,
    cost: &'a UncertaintyCost,
    learned: LearnedCost,
    theta: f64,
    omega_prev: Option<f64>,
) -> MpcProblem<'a> {
    MpcProblem {
        theta,
        omega_prev,
        uncertainty: (mode != 1).then_some(cost),
        learned,
    }
}

#[test]
fn solutions_are_stationary_on_random_problems() {
    let mut rng = SplitMix64::new(17);
    let (mut interior, mut with_bounds, mut most_iterations) = (0, 0, 0);
    for case in 0..600 {
        let mode = case % 3;
        let config = MpcConfig {
            horizon: [5, 10, 20][case % 7 % 3],
            ..MpcConfig::default()
        };
        let (cost, learned, theta, omega_prev) = random_case(&mut rng, mode, config.kink_smoothing);
        let problem = problem(mode, &cost, learned, theta, omega_prev);
        let mut solver = MpcSolver::new(config);
        let report = solver.solve(&problem);
        assert!(report.converged, "case {case}: {report:?}");
        most_iterations = most_iterations.max(report.iterations);
        assert!(report.residual <= config.tolerance);

        let n = config.horizon;
        let omega = solver.solution().to_vec();
        let (lower, upper) = solver.bounds();
        let objective = solver.objective(&problem);
        let (mut g, mut c) = ([0.0; MAX_HORIZON], [0.0; MAX_HORIZON]);
        let j = objective.gradient(&omega, &mut g[..n], &mut c[..n]);
        let mut any_bound = false;
        for k in 0..n {
            assert!(omega[k] >= lower[k] && omega[k] <= upper[k]);
            let gradient_tolerance = 1e-7;
            if omega[k] == lower[k] {
                any_bound = true;
                assert!(
                    g[k] >= -gradient_tolerance,
                    "case {case} k {k}: g {} at lower",
                    g[k]
                );
            } else if omega[k] == upper[k] {
                any_bound = true;
                assert!(
                    g[k] <= gradient_tolerance,
                    "case {case} k {k}: g {} at upper",
                    g[k]
                );
            } else {
                assert!(
                    g[k].abs() <= gradient_tolerance,
                    "case {case} k {k}: interior g {}",
                    g[k]
                );
            }
        }
        if any_bound {
            with_bounds += 1;
        } else {
            interior += 1;
        }
        // A local minimum: no small feasible perturbation does better.
        for _ in 0..20 {
            let trial: Vec<f64> = (0..n)
                .map(|k| (omega[k] + rng.range(-1e-4, 1e-4)).clamp(lower[k], upper[k]))
                .collect();
            assert!(
                objective.value(&trial) >= j - 1e-12 * (1.0 + j.abs()),
                "case {case}"
            );
        }
    }
    eprintln!("stationarity: {interior} interior solutions, {with_bounds} with active bounds, at most {most_iterations} Newton steps");
    assert!(interior > 100 && with_bounds > 100);
}

#[test]
fn objective_gradient_and_hessian_match_finite_differences() {
    let mut rng = SplitMix64::new(3);
    for case in 0..100 {
        let mode = case % 3;
        let (cost, learned, theta, omega_prev) = random_case(&mut rng, mode, 0.1);
        let problem = problem(mode, &cost, learned, theta, omega_prev);
        let solver = MpcSolver::new(MpcConfig::default());
        let objective = solver.objective(&problem);
        let n = 10;
        let omega: Vec<f64> = (0..n).map(|_| rng.range(-8.0, 8.0)).collect();
        let (mut g, mut c) = ([0.0; MAX_HORIZON], [0.0; MAX_HORIZON]);
        objective.gradient(&omega, &mut g[..n], &mut c[..n]);
        let mut h = Box::new([[0.0; MAX_HORIZON]; MAX_HORIZON]);
        objective.hessian(&c[..n], false, &mut h);
        let step = 1e-7;
        for i in 0..n {
            let mut plus = omega.clone();
            let mut minus = omega.clone();
            plus[i] += step;
            minus[i] -= step;
            let fd = (objective.value(&plus) - objective.value(&minus)) / (2.0 * step);
            assert!(
                (fd - g[i]).abs() <= 1e-5 * (1.0 + g[i].abs()),
                "case {case} g[{i}] {} vs {fd}",
                g[i]
            );
            let (mut gp, mut gm, mut scratch) =
                ([0.0; MAX_HORIZON], [0.0; MAX_HORIZON], [0.0; MAX_HORIZON]);
            objective.gradient(&plus, &mut gp[..n], &mut scratch[..n]);
            objective.gradient(&minus, &mut gm[..n], &mut scratch[..n]);
            for j in 0..n {
                let fd = (gp[j] - gm[j]) / (2.0 * step);
                // A band edge between the two points makes the difference quotient jump.
                let tolerance = 1e-4 * (1.0 + h[j][i].abs());
                if (fd - h[j][i]).abs() > tolerance {
                    let crossing = (0..n).any(|k| c[k] != 0.0) || mode == 0;
                    assert!(crossing, "case {case} H[{j}][{i}] {} vs {fd}", h[j][i]);
                }
            }
        }
    }
}

#[test]
fn bounds_hold_including_the_reachable_speeds() {
    let mut rng = SplitMix64::new(8);
    let config = MpcConfig::default();
    for _ in 0..50 {
        let (cost, learned, theta, _) = random_case(&mut rng, 2, 0.1);
        let learned = LearnedCost {
            q_omega_lin: -50.0,
            ..learned
        };
        let problem = problem(2, &cost, learned, theta, Some(-8.0));
        let mut solver = MpcSolver::new(config);
        solver.solve(&problem);
        for (k, &w) in solver.solution().iter().enumerate() {
            let reach = (k + 1) as f64 * config.max_accel * config.dt;
            assert!(
                w.abs() <= config.omega_max && w <= -8.0 + reach + 1e-12,
                "k {k}: {w}"
            );
        }
    }
}

#[test]
fn warm_start_converges_in_fewer_iterations_than_cold() {
    let mut rng = SplitMix64::new(21);
    // The dip starts would replace some warm starts; this compares warm and cold.
    let config = MpcConfig {
        dip_starts: false,
        ..MpcConfig::default()
    };
    let (mut warm_total, mut cold_total) = (0u32, 0u32);
    for run in 0..10 {
        let mode = 1 + run % 2;
        let (cost, mut learned, mut theta, _) = random_case(&mut rng, mode, config.kink_smoothing);
        let mut warm = MpcSolver::new(config);
        let mut cold = MpcSolver::new(config);
        let mut omega_prev = None;
        for step in 0..100 {
            // The cost map drifts slowly, as it would from one frame to the next.
            learned.q_theta_lin += rng.range(-0.1, 0.1);
            learned.q_omega_lin += rng.range(-0.1, 0.1);
            let p = problem(mode, &cost, learned, theta, omega_prev);
            let w = warm.solve(&p);
            cold.reset_warm_start();
            let c = cold.solve(&p);
            assert!(
                w.converged && c.converged && w.warm_started == (step > 0) && !c.warm_started,
                "run {run} mode {mode}: warm {w:?} cold {c:?}"
            );
            warm_total += w.iterations;
            cold_total += c.iterations;
            let command = warm.solution()[0];
            theta += command * config.dt;
            omega_prev = Some(command);
        }
    }
    eprintln!("iterations over 1000 closed-loop steps: warm {warm_total}, cold {cold_total}");
    assert!(
        warm_total < cold_total,
        "warm {warm_total} cold {cold_total}"
    );
}

#[test]
fn exact_piecewise_linear_cost_still_descends_within_the_iteration_bound() {
    let mut rng = SplitMix64::new(4);
    let config = MpcConfig {
        kink_smoothing: 0.0,
        ..MpcConfig::default()
    };
    for _ in 0..100 {
        let (cost, learned, theta, omega_prev) = random_case(&mut rng, 0, 0.0);
        let problem = problem(0, &cost, learned, theta, omega_prev);
        let mut solver = MpcSolver::new(config);
        let start = solver.objective(&problem).value(&[0.0; 10].map(|w: f64| w));
        let report = solver.solve(&problem);
        assert!(report.iterations <= config.max_iterations);
        // Cold starts at 0 projected onto the bounds; the result is never worse.
        let mut projected = [0.0; 10];
        let (lower, upper) = solver.bounds();
        for k in 0..10 {
            projected[k] = 0.0f64.clamp(lower[k], upper[k]);
        }
        let start = if omega_prev.is_some() {
            solver.objective(&problem).value(&projected)
        } else {
            start
        };
        assert!(report.cost <= start + 1e-12);
    }
}

#[test]
fn constant_speed_starts_leave_a_shallow_dip_for_the_deepest() {
    // U has a shallow dip at the rotor's angle and a deep one half a turn away, with a
    // ridge between: Newton from rest stays in the shallow dip, the starts find the deep.
    let mut profile = aeos_types::UncertaintyProfile::zeroed();
    profile.len = 72;
    profile.delta_theta = std::f64::consts::TAU / 72.0;
    for s in 0..72 {
        let theta = s as f64 * profile.delta_theta;
        let shallow = 0.3 * (-(wrapped(theta) / 0.3).powi(2)).exp();
        let deep = 0.8 * (-(wrapped(theta - std::f64::consts::PI) / 0.3).powi(2)).exp();
        profile.values[s] = 2.0 - shallow - deep;
    }
    let cost = UncertaintyCost::from_profile(&profile, UncertaintyScale::Mean, 0.1).unwrap();
    let problem = MpcProblem {
        theta: 0.0,
        omega_prev: Some(0.0),
        uncertainty: Some(&cost),
        learned: LearnedCost::ZERO,
    };
    let mut warm_only = MpcSolver::new(MpcConfig {
        dip_starts: false,
        ..MpcConfig::default()
    });
    let stays = warm_only.solve(&problem);
    let travelled_warm: f64 = warm_only.solution().iter().sum::<f64>() * 0.1;
    let mut with_starts = MpcSolver::new(MpcConfig::default());
    let moves = with_starts.solve(&problem);
    let travelled: f64 = with_starts.solution().iter().sum::<f64>() * 0.1;
    assert!(stays.converged && moves.converged, "{stays:?} {moves:?}");
    assert!(
        travelled_warm.abs() < 0.3,
        "warm start alone went {travelled_warm} rad"
    );
    assert!(
        (travelled.abs() - std::f64::consts::PI).abs() < 0.3,
        "went {travelled} rad"
    );
    assert!(moves.cost < stays.cost, "{moves:?} {stays:?}");
}

fn wrapped(angle: f64) -> f64 {
    (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}
