//! `aeos bench cost-map`: the trained cost map on the observations of real closed-loop
//! flights. Each scene's held-out part is flown from its start by aeos on the f32
//! reference; at every control step the step's encoded input goes through both the f32
//! and the compact int8 network, and the MPC is solved (cold) with each. It reports how
//! far apart their coefficients and first commands are, and the time of the compact
//! network plus the solve per step.

use std::path::PathBuf;
use std::process::ExitCode;

use aeos_controller::{
    CompactCostMap, Inference, LearnedCost, MpcProblem, MpcSolver, NeuralCostMap, Policy,
    UncertaintyCost,
};
use aeos_pipeline::{ClosedLoop, NoRecorder, Start};
use aeos_types::NoClock;
use anyhow::Context;
use clap::Args;
use hdrhistogram::Histogram;

use crate::commands::eval::flight::time_at_length_fraction;
use crate::commands::eval::jobs::SceneRef;
use crate::commands::eval::settings::EvalSettings;
use crate::onboard_config::OnboardConfig;

#[derive(Debug, Args)]
pub struct CostMapArgs {
    /// The f32 reference weights.
    #[arg(long, default_value = "models/aeos-cost-map.ncm")]
    pub weights: PathBuf,
    /// The compact weights to compare (default: quantised from --weights at load).
    #[arg(long)]
    pub compact: Option<PathBuf>,
    /// Scenes, comma-separated (default: all eight).
    #[arg(long, value_delimiter = ',')]
    pub scenes: Vec<String>,
    #[arg(long, default_value = "mid360-tilted")]
    pub sensor: String,
    /// Seconds flown from the start of each held-out part.
    #[arg(long, default_value_t = 30.0)]
    pub seconds: f64,
    /// The evaluation's protocol and realism settings.
    #[arg(long, default_value = "config/eval.toml")]
    pub settings: PathBuf,
    /// Onboard configuration of the stages (default: config/onboard.toml if present).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// One scene's comparison.
#[derive(Default)]
struct Agreement {
    steps: u64,
    /// Largest |compact - f32| / f32 of q_theta and q_omega.
    quadratic_rel: f64,
    /// Largest |compact - f32| of the two linear terms.
    linear_abs: f64,
    /// |omega*_1(compact) - omega*_1(f32)|, rad/s, in micro-rad/s.
    command_diff: Option<Histogram<u64>>,
    /// Compact network plus the solve, ns.
    compact_ns: Option<Histogram<u64>>,
    f32_ns: Option<Histogram<u64>>,
    mean_abs_command: f64,
}

fn histogram() -> anyhow::Result<Histogram<u64>> {
    Ok(Histogram::new_with_bounds(1, 60_000_000_000, 3)?)
}

pub fn run(args: CostMapArgs) -> anyhow::Result<ExitCode> {
    let settings = EvalSettings::load(&args.settings)?;
    let (onboard, _) = OnboardConfig::load_or_default(args.config.as_deref())?;
    let sensor = aeos_types::SensorModel::preset(&args.sensor)
        .with_context(|| format!("--sensor {:?}", args.sensor))?;
    if !(args.seconds > 0.0 && args.seconds.is_finite()) {
        anyhow::bail!("--seconds must be positive, got {}", args.seconds);
    }
    let network = NeuralCostMap::load(&args.weights)?;
    let compact = match &args.compact {
        Some(path) => CompactCostMap::load(path)?,
        None => network.compact(),
    };
    let scenes = crate::commands::train::scene_refs(&args.scenes)?;
    println!(
        "Weights {} against {}; {} s of each held-out part, {}.\n",
        args.weights.display(),
        args.compact
            .as_ref()
            .map_or("their quantisation at load".to_string(), |p| p
                .display()
                .to_string()),
        args.seconds,
        args.sensor
    );
    println!("| scene | steps | max rel. diff q_theta, q_omega | max abs. diff linear terms | command diff p50 / p99 / max rad/s | compact + solve us p50 / p99 / max | f32 + solve us p50 / p99 | mean abs omega rad/s |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut all_compact = histogram()?;
    for scene_ref in &scenes {
        let a = fly(
            &onboard, &settings, &sensor, scene_ref, &args, &network, &compact,
        )?;
        let (Some(diff), Some(c), Some(f)) = (&a.command_diff, &a.compact_ns, &a.f32_ns) else {
            println!("| {} | 0 | | | | | | |", scene_ref.name());
            continue;
        };
        all_compact.add(c)?;
        let us = |h: &Histogram<u64>, q: f64| h.value_at_quantile(q) as f64 / 1e3;
        let rad = |h: &Histogram<u64>, q: f64| h.value_at_quantile(q) as f64 / 1e6;
        println!(
            "| {} | {} | {:.2e} | {:.2e} | {:.1e} / {:.1e} / {:.1e} | {:.1} / {:.1} / {:.1} | {:.1} / {:.1} | {:.2} |",
            scene_ref.name(),
            a.steps,
            a.quadratic_rel,
            a.linear_abs,
            rad(diff, 0.5),
            rad(diff, 0.99),
            diff.max() as f64 / 1e6,
            us(c, 0.5),
            us(c, 0.99),
            c.max() as f64 / 1e3,
            us(f, 0.5),
            us(f, 0.99),
            a.mean_abs_command,
        );
    }
    if !all_compact.is_empty() {
        println!(
            "\nAll scenes, compact network + solve: p50 {:.1} us, p99 {:.1} us, max {:.1} us over {} steps.",
            all_compact.value_at_quantile(0.5) as f64 / 1e3,
            all_compact.value_at_quantile(0.99) as f64 / 1e3,
            all_compact.max() as f64 / 1e3,
            all_compact.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn fly(
    onboard: &OnboardConfig,
    settings: &EvalSettings,
    sensor: &aeos_types::SensorModel,
    scene_ref: &SceneRef,
    args: &CostMapArgs,
    network: &NeuralCostMap,
    compact: &CompactCostMap,
) -> anyhow::Result<Agreement> {
    let (scene, trajectory) = scene_ref.load(&settings.protocol)?;
    let mut config = crate::commands::fly::closed_loop_config(
        onboard,
        sensor.clone(),
        Policy::Aeos,
        settings.protocol.initial_rotor_speed,
    )?;
    config.sim.realism = settings.realism.clone();
    config.sim.seed = 1;
    let start_ns = time_at_length_fraction(&trajectory, settings.protocol.train_fraction);
    config.start = Start::FromTruth { at_ns: start_ns };
    let controller = {
        let active = config
            .active
            .as_mut()
            .context("the closed loop has no controller")?;
        active.controller.weights = Some(args.weights.clone());
        active.controller.inference = Inference::F32;
        active.controller.clone()
    };
    let end_ns = start_ns + (args.seconds * 1e9) as u64;
    let mut closed_loop = ClosedLoop::new(scene, trajectory, config)?;
    let mut uncertainty = UncertaintyCost::new(controller.mpc.kink_smoothing)?;
    let mut solver = MpcSolver::new(controller.mpc);
    let mut a = Agreement {
        command_diff: Some(histogram()?),
        compact_ns: Some(histogram()?),
        f32_ns: Some(histogram()?),
        ..Agreement::default()
    };
    let mut last_command: Option<f64> = None;
    let mut sum_abs = 0.0;
    while closed_loop.time_ns() < end_ns {
        let Some(out) = closed_loop.step(None, &NoClock, &mut NoRecorder)? else {
            break;
        };
        let Some(command) = out.command else {
            continue;
        };
        let active = closed_loop.active().context("no active chain")?;
        if let Some(problem) = active.controller().weights_problem() {
            anyhow::bail!("{problem}");
        }
        let input = active.controller().network_input();
        if uncertainty
            .rebuild(active.profile(), controller.uncertainty_scale)
            .is_err()
        {
            last_command = Some(command);
            continue;
        }
        let theta = f64::from(input.state[6]) * std::f64::consts::PI;
        let mut solve = |learned: &dyn Fn() -> LearnedCost| -> (f64, u64) {
            let started = std::time::Instant::now();
            let cost = learned();
            solver.solve(&MpcProblem {
                theta,
                omega_prev: last_command,
                uncertainty: Some(&uncertainty),
                learned: cost,
            });
            let first = solver.solution()[0];
            (first, started.elapsed().as_nanos() as u64)
        };
        let (omega_compact, compact_ns) = solve(&|| compact.infer(input));
        let (omega_f32, f32_ns) = solve(&|| network.infer(input));
        let (lc, lf) = (compact.infer(input), network.infer(input));
        for (c, f) in [(lc.q_theta, lf.q_theta), (lc.q_omega, lf.q_omega)] {
            a.quadratic_rel = a.quadratic_rel.max((c - f).abs() / f.abs().max(1e-12));
        }
        for (c, f) in [
            (lc.q_theta_lin, lf.q_theta_lin),
            (lc.q_omega_lin, lf.q_omega_lin),
        ] {
            a.linear_abs = a.linear_abs.max((c - f).abs());
        }
        let record = |h: &mut Option<Histogram<u64>>, v: u64| {
            if let Some(h) = h.as_mut() {
                h.saturating_record(v.max(1));
            }
        };
        record(
            &mut a.command_diff,
            ((omega_compact - omega_f32).abs() * 1e6).round() as u64,
        );
        record(&mut a.compact_ns, compact_ns);
        record(&mut a.f32_ns, f32_ns);
        a.steps += 1;
        sum_abs += command.abs();
        last_command = Some(command);
    }
    a.mean_abs_command = sum_abs / a.steps.max(1) as f64;
    Ok(a)
}
