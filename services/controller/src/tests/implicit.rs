use super::mpc::{problem, random_case};
use crate::{
    implicit_gradient, LearnedCost, MpcConfig, MpcProblem, MpcSolver, SplitMix64, UncertaintyCost,
};

/// Which piece of the smoothed C_unc each theta_k is on (3 per knot interval: rounded
/// kink at the start, straight, rounded kink at the end) and which speeds sit on a bound
/// (-1, 0, 1); the implicit gradient holds while these stay the same. `None` when some
/// theta_k or omega_k is too close to a change for a finite difference to stay on one side.
#[derive(Debug, PartialEq)]
struct Signature {
    pieces: Vec<i64>,
    bounds: Vec<i8>,
}

fn signature(
    solver: &MpcSolver,
    problem: &MpcProblem,
    cost: &UncertaintyCost,
) -> Option<Signature> {
    let config = solver.config();
    let (lower, upper) = solver.bounds();
    let eta = cost.kink_smoothing();
    let margin = 1e-4;
    let mut theta = problem.theta;
    let mut signature = Signature {
        pieces: Vec::new(),
        bounds: Vec::new(),
    };
    for (k, &w) in solver.solution().iter().enumerate() {
        theta += config.dt * w;
        if problem.uncertainty.is_some() {
            let s = ((theta - cost.theta0()) / cost.delta_theta()).rem_euclid(cost.len() as f64);
            let frac = s - s.floor();
            if (frac - eta).abs() < margin || (frac - (1.0 - eta)).abs() < margin {
                return None;
            }
            let zone = if frac < eta {
                0
            } else if frac > 1.0 - eta {
                2
            } else {
                1
            };
            signature.pieces.push(3 * s.floor() as i64 + zone);
        }
        let at = if w == lower[k] {
            -1
        } else if w == upper[k] {
            1
        } else {
            0
        };
        if at == 0 && (w - lower[k] < margin || upper[k] - w < margin) {
            return None;
        }
        signature.bounds.push(at);
    }
    Some(signature)
}

#[test]
fn implicit_gradient_matches_finite_differences_of_resolving() {
    let mut rng = SplitMix64::new(99);
    let config = MpcConfig {
        tolerance: 1e-12,
        ..MpcConfig::default()
    };
    let (mut checked, mut with_bound, mut in_band) = (0, 0, 0);
    #[allow(clippy::needless_range_loop)]
    for case in 0..400 {
        let mode = 1 + case % 2;
        let (cost, learned, theta, omega_prev) = random_case(&mut rng, mode, config.kink_smoothing);
        let base = problem(mode, &cost, learned, theta, omega_prev);
        let mut solver = MpcSolver::new(config);
        assert!(solver.solve(&base).converged);
        let Some(base_signature) = signature(&solver, &base, &cost) else {
            continue;
        };
        let star = solver.solution().to_vec();
        let gradient = implicit_gradient(&solver, &base).unwrap();
        let phi = learned.as_array();
        let mut consistent = true;
        let mut fd = vec![[0.0; 4]; star.len()];
        for p in 0..4 {
            let h = 1e-6 * (1.0 + phi[p].abs());
            let solve_at = |delta: f64| {
                let mut shifted = phi;
                shifted[p] += delta;
                let perturbed = MpcProblem {
                    learned: LearnedCost::from_array(shifted),
                    ..base
                };
                let mut s = MpcSolver::new(config);
                assert!(s.solve_from(&perturbed, &star).converged);
                let same = signature(&s, &perturbed, &cost).as_ref() == Some(&base_signature);
                (s.solution().to_vec(), same)
            };
            let ((plus, same_plus), (minus, same_minus)) = (solve_at(h), solve_at(-h));
            consistent &= same_plus && same_minus;
            for k in 0..star.len() {
                fd[k][p] = (plus[k] - minus[k]) / (2.0 * h);
            }
        }
        if !consistent {
            continue;
        }
        checked += 1;
        with_bound += base_signature.bounds.iter().any(|&b| b != 0) as usize;
        in_band += base_signature.pieces.iter().any(|&z| z % 3 != 1) as usize;
        for k in 0..star.len() {
            let row = gradient.row(k);
            for p in 0..4 {
                let scale = 1.0 + row[p].abs().max(fd[k][p].abs());
                assert!(
                    (row[p] - fd[k][p]).abs() <= 1e-6 * scale,
                    "case {case} d omega_{k} / d phi_{p}: implicit {} finite difference {}",
                    row[p],
                    fd[k][p]
                );
            }
        }
    }
    eprintln!("implicit gradient: {checked} problems checked, {with_bound} with active bounds, {in_band} with a theta_k in a rounded kink");
    assert!(checked >= 100 && with_bound >= 10 && in_band >= 10);
}
