//! `aeos train`: the learned cost map trained by PPO through the differentiable MPC
//! (aeos-learn) in the closed loop of the evaluation's realism. Episodes are windows of the
//! training part (the first `train_fraction` of each trajectory, by length), flown from the
//! true state there. Resumable bit for bit from its checkpoints.
//!
//! The two costs are made commensurate by the output mapping the training starts from:
//! q in [1e-4, 10] (1e-4 is rho), linear terms within +-1, and the output layer started at
//! weights x 0.01 with the quadratic heads' biases at -3, so that the untrained C_nn is
//! about rho omega^2 and the first policy is the C_unc-only MPC. The mapping is saved with
//! the weights.

mod curve;
mod heldout;
mod record;
mod reward_of;
mod run_args;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use aeos_controller::{NeuralCostMap, OutputMapping, Policy, SplitMix64};
use aeos_learn::checkpoint::Checkpoint;
use aeos_learn::env::{EpisodeWindows, TrainingEnv};
use aeos_learn::ppo::{Ppo, PpoConfig};
use aeos_learn::reward::RewardConfig;
use aeos_learn::rollout::Actor;
use aeos_learn::trainer::{Trainer, TrainerConfig};
use aeos_learn::{GaussianMpcPolicy, Mlp};
use aeos_pipeline::ClosedLoop;
use aeos_sim::scene::SceneKind;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use crate::commands::eval::flight::time_at_length_fraction;
use crate::commands::eval::jobs::SceneRef;
use crate::commands::eval::settings::EvalSettings;
use crate::onboard_config::OnboardConfig;

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Scenes to train on, comma-separated (default: all eight).
    #[arg(long, value_delimiter = ',')]
    pub scenes: Vec<String>,
    #[arg(long, default_value = "mid360-tilted")]
    pub sensor: String,
    /// Environment steps (control periods of 0.1 s) of the whole run.
    #[arg(long, default_value_t = 500_000)]
    pub steps: u64,
    /// Environments flying at once (one per core).
    #[arg(long, default_value_t = 2)]
    pub envs: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Learner steps per environment and update (600: one 60 s episode).
    #[arg(long, default_value_t = 600)]
    pub steps_per_update: usize,
    /// Episode length, s (shorter where a scene's training part is shorter).
    #[arg(long, default_value_t = 60.0)]
    pub episode_s: f64,
    /// Write a checkpoint every this many updates (and at the end).
    #[arg(long, default_value_t = 5)]
    pub checkpoint_every: u64,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Stop after this many updates of this invocation (a checkpoint is written), to
    /// split a long run across sessions; `--resume` goes on. 0 with `--resume` writes the
    /// checkpoint's weights files again and flies nothing.
    #[arg(long)]
    pub max_updates: Option<u64>,
    /// The evaluation's protocol and realism settings (the training flies the same).
    #[arg(long, default_value = "config/eval.toml")]
    pub settings: PathBuf,
    /// Onboard configuration of the stages (default: config/onboard.toml if present).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Adam's learning rate at the start; it falls linearly to 0 over the run.
    #[arg(long, default_value_t = PpoConfig::default().learning_rate)]
    pub learning_rate: f64,
    /// Passes over an update's samples (fewer when the KL stop ends an update early).
    #[arg(long, default_value_t = PpoConfig::default().epochs)]
    pub epochs: usize,
    /// Judge the policy every this many updates (and before the first): its mean command
    /// flies the first --heldout-s of each training scene's held-out part, and the APE goes
    /// into heldout.csv and the learning curve. 0: never.
    #[arg(long, default_value_t = 25)]
    pub heldout_every: u64,
    /// Seconds of each held-out part the judgement flies.
    #[arg(long, default_value_t = 60.0)]
    pub heldout_s: f64,
    /// Correlation time of the exploration noise, s: each step's noise carries
    /// exp(-0.1 s / this) of the one before (an AR(1) process of the same sd). 0, the
    /// default, is white noise, the paper's Gaussian policy.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exploration_correlation_s: f64,
    /// Fly these reference policies (fixed-slow, fixed-fast, random, mpc, nn-only, aeos)
    /// over the same episode windows as the learner, write reward-of.md (the reward each
    /// gets, and the odometry error at each window's end) into --out, and stop: whether the
    /// reward tells the policies apart, before a run is spent on it.
    #[arg(long, value_delimiter = ',')]
    pub reward_of: Vec<String>,
    /// Episodes per scene and policy for --reward-of.
    #[arg(long, default_value_t = 4)]
    pub episodes: usize,
    #[arg(long, default_value = "out/train")]
    pub out: PathBuf,
}

/// The mapping and log sigma training starts from (see the module's doc).
const TRAIN_MAPPING: OutputMapping = OutputMapping {
    q_min: 1e-4,
    q_max: 10.0,
    lin_scale: 1.0,
};
const INITIAL_LOG_SIGMA: f64 = 0.0;
const CRITIC_HIDDEN: usize = 64;

pub fn run(mut args: TrainArgs) -> anyhow::Result<ExitCode> {
    let out = args.resume.clone().unwrap_or_else(|| args.out.clone());
    crate::out_dir::prepare(
        &out,
        if args.resume.is_some() {
            "--resume"
        } else {
            "--out"
        },
    )?;
    let kept = if args.resume.is_some() {
        run_args::RunArgs::load(&out)?
    } else {
        None
    };
    let kept_before = kept.is_some();
    if let Some(kept) = kept {
        if kept != run_args::RunArgs::of(&args) {
            tracing::info!(
                "--resume {}: the run's own settings (args.json), not the flags given",
                out.display()
            );
        }
        kept.apply(&mut args);
    }
    // The weights files name the code that trained them: taken now, before a rebuild can
    // replace the binary under a long run.
    crate::commands::eval::jobs::code_version()?;
    let settings = EvalSettings::load(&args.settings)?;
    let (onboard, _) = OnboardConfig::load_or_default(args.config.as_deref())?;
    let sensor = aeos_types::SensorModel::preset(&args.sensor)
        .with_context(|| format!("--sensor {:?}", args.sensor))?;
    let scenes = scene_refs(&args.scenes)?;
    if !args.reward_of.is_empty() {
        if args.resume.is_some() {
            anyhow::bail!("--reward-of flies reference policies; it does not resume a run");
        }
        let policies = reward_of::parse_policies(&args.reward_of)?;
        let probe = reward_of::Probe {
            onboard: &onboard,
            settings: &settings,
            sensor: &sensor,
            episode_s: args.episode_s,
            seed: args.seed,
            episodes: args.episodes,
        };
        reward_of::run(&probe, &scenes, &policies, &out)?;
        return Ok(ExitCode::SUCCESS);
    }
    if args.envs == 0 || args.steps_per_update == 0 {
        anyhow::bail!("--envs and --steps-per-update must be at least 1");
    }
    if !(args.learning_rate > 0.0 && args.learning_rate < 1.0) || args.epochs == 0 {
        anyhow::bail!(
            "--learning-rate must be in (0, 1) and --epochs at least 1 (got {} and {})",
            args.learning_rate,
            args.epochs
        );
    }
    let ppo_config = PpoConfig {
        workers: args.envs,
        learning_rate: args.learning_rate,
        epochs: args.epochs,
        ..PpoConfig::default()
    };
    let reward = RewardConfig::default();
    let mpc = onboard.controller.mpc;
    let noise_correlation =
        aeos_learn::exploration::correlation_of(args.exploration_correlation_s, mpc.dt)
            .context("--exploration-correlation-s")?;
    let mut run_description = format!(
        "scenes {:?} sensor {} seed {} envs {} steps {} per update {} episode {} s\n{ppo_config:?}\n{reward:?}\n{TRAIN_MAPPING:?} log sigma {INITIAL_LOG_SIGMA} critic {CRITIC_HIDDEN}\n{:?}\n{:?}",
        scenes.iter().map(SceneRef::name).collect::<Vec<_>>(),
        args.sensor,
        args.seed,
        args.envs,
        args.steps,
        args.steps_per_update,
        args.episode_s,
        settings.protocol,
        settings.realism,
    );
    // Only when set, so that runs with white noise resume from their checkpoints.
    if noise_correlation > 0.0 {
        run_description += &format!(
            "\nexploration noise correlated over {} s (phi {noise_correlation})",
            args.exploration_correlation_s
        );
    }

    if !(args.heldout_s.is_finite() && args.heldout_s > 0.0) {
        anyhow::bail!("--heldout-s must be positive (got {})", args.heldout_s);
    }
    let mut actors = Vec::new();
    let mut judge = heldout::HeldOutJudge {
        envs: Vec::new(),
        every: args.heldout_every,
    };
    for (index, scene_ref) in scenes.iter().enumerate() {
        let (scene, trajectory) = scene_ref.load(&settings.protocol)?;
        if args.heldout_every > 0 {
            judge.envs.push((
                scene.name.clone(),
                actor(
                    &onboard,
                    &settings,
                    &sensor,
                    Arc::clone(&scene),
                    trajectory.clone(),
                    Windows::HeldOut {
                        seconds: args.heldout_s,
                    },
                    args.seed,
                    index as u64,
                    Policy::Mpc,
                )?,
            ));
        }
        actors.push(actor(
            &onboard,
            &settings,
            &sensor,
            scene,
            trajectory,
            Windows::Training {
                episode_s: args.episode_s,
            },
            args.seed,
            index as u64,
            Policy::Mpc,
        )?);
    }
    let mut network = NeuralCostMap::seeded(args.seed);
    network.set_mapping(TRAIN_MAPPING);
    let mut network = Mlp::from_cost_map(&network);
    start_near_the_mpc(&mut network);
    let policy = GaussianMpcPolicy::new(network, TRAIN_MAPPING, INITIAL_LOG_SIGMA, mpc)?
        .with_noise_correlation(noise_correlation)?;
    let critic_shapes = [
        (aeos_controller::NETWORK_INPUTS, CRITIC_HIDDEN),
        (CRITIC_HIDDEN, CRITIC_HIDDEN),
        (CRITIC_HIDDEN, 1),
    ];
    let critic = Mlp::seeded(&critic_shapes, args.seed ^ 0xC817, 1.0)?;
    let mut trainer = Trainer {
        ppo: Ppo::new(policy, critic, ppo_config, args.seed),
        actors,
        config: TrainerConfig {
            steps_per_actor: args.steps_per_update,
            actors_per_update: args.envs,
            total_steps: args.steps,
        },
        updates: 0,
        env_steps: 0,
    };
    let checkpoint_path = out.join("checkpoint.bin");
    let heldout_csv = out.join("heldout.csv");
    if args.resume.is_some() {
        let checkpoint = Checkpoint::load(&checkpoint_path).map_err(|e| {
            let previous = aeos_learn::checkpoint::previous_path(&checkpoint_path);
            let hint = match Checkpoint::load(&previous) {
                Ok(p) => format!(
                    "; the one before it, {} (update {}), is intact: move it to {} to resume from there",
                    previous.display(),
                    p.meta.updates,
                    checkpoint_path.display()
                ),
                Err(_) => String::new(),
            };
            anyhow::anyhow!("--resume {}: {e}{hint}", out.display())
        })?;
        trainer
            .restore(&checkpoint, &run_description)
            .with_context(|| format!("--resume from {}", checkpoint_path.display()))?;
        record::truncate_csv(&out.join("train.csv"), trainer.updates)?;
        if heldout_csv.exists() {
            record::truncate_csv(&heldout_csv, trainer.updates)?;
        } else {
            heldout::start_csv(&heldout_csv)?;
        }
        if !kept_before {
            // A run from before args.json: its flags are now checked against the checkpoint.
            run_args::RunArgs::of(&args).save(&out)?;
        }
        tracing::info!(
            updates = trainer.updates,
            env_steps = trainer.env_steps,
            "resumed from {}",
            checkpoint_path.display()
        );
    } else {
        std::fs::write(out.join("run.txt"), &run_description)?;
        run_args::RunArgs::of(&args).save(&out)?;
        record::start_csv(&out.join("train.csv"))?;
        heldout::start_csv(&heldout_csv)?;
    }

    let bar = ProgressBar::new(args.steps);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{bar:30}] {pos}/{len} steps {msg} ({elapsed} elapsed, ETA {eta})",
        )?
        .progress_chars("=> "),
    );
    bar.set_position(trainer.env_steps);
    if args.max_updates != Some(0)
        && !trainer.done()
        && judge.due(trainer.updates)
        && heldout::last_update(&heldout_csv)? != Some(trainer.updates)
    {
        judge.record(&trainer, &heldout_csv, &bar)?;
    }
    let run_started = std::time::Instant::now();
    let steps_at_start = trainer.env_steps;
    let updates_at_start = trainer.updates;
    while args.max_updates != Some(0) && !trainer.done() {
        let update_started = std::time::Instant::now();
        let row = trainer.update()?;
        let wall = update_started.elapsed().as_secs_f64();
        let steps_per_s = (trainer.env_steps - steps_at_start) as f64
            / run_started.elapsed().as_secs_f64().max(1e-9);
        record::append_csv(&out.join("train.csv"), &row, wall, steps_per_s)?;
        if judge.due(trainer.updates) || (trainer.done() && judge.every > 0) {
            judge.record(&trainer, &heldout_csv, &bar)?;
        }
        bar.set_position(trainer.env_steps);
        bar.set_message(format!(
            "{steps_per_s:.0} steps/s, reward {:.3}, KL {:.4}, sigma {:.2}",
            row.rollout.mean_reward, row.stats.approx_kl, row.sigma
        ));
        let stopping = args
            .max_updates
            .is_some_and(|n| trainer.updates - updates_at_start >= n);
        if trainer.updates.is_multiple_of(args.checkpoint_every.max(1))
            || trainer.done()
            || stopping
        {
            trainer
                .checkpoint(&run_description)
                .save(&checkpoint_path)?;
            record::write_weights(&out, &trainer, &run_description)?;
            if let Err(e) = curve::draw(
                &out.join("train.csv"),
                &heldout_csv,
                &out.join("learning_curve.png"),
            ) {
                bar.suspend(|| tracing::warn!("learning_curve.png not drawn: {e:#}"));
            }
        }
        if stopping {
            break;
        }
    }
    bar.finish_and_clear();
    if trainer.updates == updates_at_start {
        // A finished run resumed, or --max-updates 0: the weights and the curve again, from
        // the checkpoint and the CSV.
        record::write_weights(&out, &trainer, &run_description)?;
        curve::draw(
            &out.join("train.csv"),
            &heldout_csv,
            &out.join("learning_curve.png"),
        )?;
    }
    println!(
        "{} updates, {} environment steps; wrote {}",
        trainer.updates,
        trainer.env_steps,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn scene_refs(names: &[String]) -> anyhow::Result<Vec<SceneRef>> {
    if names.is_empty() {
        return Ok(SceneKind::ALL
            .iter()
            .map(|&k| SceneRef::Generated(k))
            .collect());
    }
    names
        .iter()
        .map(|name| {
            SceneKind::from_name(name)
                .map(SceneRef::Generated)
                .with_context(|| format!("--scenes: unknown scene {name:?}"))
        })
        .collect()
}

/// The output layer scaled down and the quadratic heads started low: C_nn starts near
/// rho omega^2 (see the module's doc).
fn start_near_the_mpc(network: &mut Mlp) {
    let last = network.shapes().len() - 1;
    let (inputs, outputs) = network.shapes()[last];
    for o in 0..outputs {
        for i in 0..inputs {
            let k = network.index_of(last, o, i);
            network.params_mut()[k] *= 0.01;
        }
        let bias = network.index_of(last, o, inputs);
        network.params_mut()[bias] = if o < 2 { -3.0 } else { 0.0 };
    }
}

/// Which windows an environment flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Windows {
    /// Episodes of `episode_s` drawn from the training part.
    Training { episode_s: f64 },
    /// Always the first `seconds` of the held-out part, on noise seeds of their own.
    HeldOut { seconds: f64 },
}

#[allow(clippy::too_many_arguments)]
fn actor(
    onboard: &OnboardConfig,
    settings: &EvalSettings,
    sensor: &aeos_types::SensorModel,
    scene: Arc<aeos_sim::scene::Scene>,
    trajectory: aeos_sim::motion::Trajectory,
    windows: Windows,
    seed: u64,
    index: u64,
    policy: Policy,
) -> anyhow::Result<Actor> {
    let name = scene.name.clone();
    let mut config = crate::commands::fly::closed_loop_config(
        onboard,
        sensor.clone(),
        policy,
        settings.protocol.initial_rotor_speed,
    )?;
    config.sim.realism = settings.realism.clone();
    let start = trajectory.start_ns();
    let train_end = time_at_length_fraction(&trajectory, settings.protocol.train_fraction);
    let shortest = onboard.controller.warmup_s + 2.0;
    let windows = match windows {
        Windows::Training { episode_s } => {
            // Training noise seeds, apart from the evaluation's.
            config.sim.seed = 1000 + 97 * seed + index;
            let train_s = (train_end - start) as f64 * 1e-9;
            let episode_s = episode_s.min(train_s);
            if episode_s < shortest {
                anyhow::bail!(
                    "scene {name}: its training part ({train_s:.1} s) is too short for an episode"
                );
            }
            EpisodeWindows {
                first_start_ns: start,
                last_start_ns: train_end - (episode_s * 1e9) as u64,
                episode_s,
            }
        }
        Windows::HeldOut { seconds } => {
            config.sim.seed = 2000 + 97 * seed + index;
            let held_out_s = trajectory.end_ns().saturating_sub(train_end) as f64 * 1e-9;
            let episode_s = seconds.min(held_out_s);
            if episode_s < shortest {
                anyhow::bail!(
                    "scene {name}: its held-out part ({held_out_s:.1} s) is too short to judge the policy on"
                );
            }
            EpisodeWindows {
                first_start_ns: train_end,
                last_start_ns: train_end,
                episode_s,
            }
        }
    };
    let closed_loop = ClosedLoop::new(scene, trajectory, config)?;
    let env = TrainingEnv::new(
        closed_loop,
        windows,
        RewardConfig::default(),
        seed ^ (index << 32),
    )?;
    Ok(Actor {
        env,
        noise: SplitMix64::new(seed.wrapping_mul(0x9E37) ^ index),
    })
}
