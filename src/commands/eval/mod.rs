//! `aeos eval`: the paper's evaluation. Every scene flown over its whole trajectory and over
//! its held-out part, by every policy, with both sensors and several noise seeds, in
//! lockstep and in parallel; each flight cached under the hash of its configuration.

pub(crate) mod flight;
pub(crate) mod jobs;
mod realism_effect;
mod report;
mod rotor_figure;
pub(crate) mod settings;
pub(crate) mod tables;
mod timing;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use aeos_controller::Policy;
use aeos_sim::motion::Trajectory;
use aeos_sim::scene::Scene;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

pub use flight::Part;
use jobs::{CachedFlight, Job, SceneRef, Selection};
use settings::EvalSettings;
use timing::Timing;

use crate::onboard_config::OnboardConfig;

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The evaluation's protocol and realism settings.
    #[arg(long, default_value = "config/eval.toml")]
    pub settings: PathBuf,
    /// Onboard configuration of the stages (default: config/onboard.toml if present).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Sensors, comma-separated (default: those of the settings).
    #[arg(long, value_delimiter = ',')]
    pub sensors: Vec<String>,
    /// Scenes, comma-separated (default: those of the settings, or all eight; `none` for
    /// only the real maps).
    #[arg(long, value_delimiter = ',')]
    pub scenes: Vec<String>,
    /// Real maps (PCD, PLY, LAS/LAZ), comma-separated, each flown along a path planned
    /// through it (default: those of the settings; `none` for none).
    #[arg(long, value_delimiter = ',')]
    pub maps: Vec<PathBuf>,
    /// Policies, comma-separated (default: those of the settings).
    #[arg(long, value_delimiter = ',')]
    pub policies: Vec<String>,
    /// Noise seeds, comma-separated (default: those of the settings).
    #[arg(long, value_delimiter = ',')]
    pub seeds: Vec<u64>,
    /// Which parts to fly (default both).
    #[arg(long, value_delimiter = ',')]
    pub part: Vec<Part>,
    /// Flights at once (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// A smoke run: two scenes, the first 20 s of each part, one seed.
    #[arg(long)]
    pub quick: bool,
    /// Fly at most this many seconds of each part (`--quick`: 20).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Write eval.md and eval.json from the flights in the cache without flying any: each
    /// flight's entry under this binary's and these settings' key, else the newest entry of
    /// any binary or settings for it (the count of each is printed).
    #[arg(long)]
    pub report_only: bool,
    /// Print the flights to fly (each scene's length and the parts' durations) and stop.
    #[arg(long)]
    pub plan: bool,
    /// Fly each realism setting alone against the ideal simulator instead (default: the
    /// road tunnel, mpc, the Mid-360, whole flights); writes realism.md.
    #[arg(long)]
    pub realism_effect: bool,
    /// Fly each generated scene's path at the speed over time of this logged flight (TUM:
    /// t x y z qx qy qz qw), e.g. a real UAV's in ../shared/data/trajectories/ctu_*.txt,
    /// instead of the settings' motion (`protocol.motion = "logged"`, `motion_log`).
    #[arg(long)]
    pub motion: Option<PathBuf>,
    /// Where eval.md, eval.json, the cache and the flights go.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
}

/// Policies that need trained weights: without them their columns stay empty.
const NEED_WEIGHTS: [Policy; 2] = [Policy::NnOnly, Policy::Aeos];

pub fn run(args: EvalArgs) -> anyhow::Result<ExitCode> {
    let mut settings = if args.settings.exists() {
        EvalSettings::load(&args.settings)?
    } else {
        anyhow::bail!(
            "--settings {}: no such file (the repository's config/eval.toml is the protocol)",
            args.settings.display()
        );
    };
    if let Some(log) = &args.motion {
        settings.protocol.motion = settings::Motion::Logged;
        settings.protocol.motion_log = Some(log.clone());
        settings.validate().context("--motion")?;
    }
    let (onboard, _) = OnboardConfig::load_or_default(args.config.as_deref())?;
    let selection = select(&args, &settings, &onboard)?;
    let scenes = SceneCache::load(&selection.scenes, &settings.protocol)?;
    let binary = jobs::code_version()?;
    let train_fraction = settings.protocol.train_fraction;
    let seconds_of = |scene: &SceneRef| -> anyhow::Result<(f64, f64)> {
        let (_, trajectory) = scenes.get(scene)?;
        let held_out_start = flight::time_at_length_fraction(&trajectory, train_fraction);
        Ok((
            trajectory.duration_s(),
            (trajectory.end_ns() - held_out_start) as f64 * 1e-9,
        ))
    };
    let variants = realism_effect::variants(&settings.realism);
    let all = if args.realism_effect {
        let mut all = Vec::new();
        for (name, realism) in &variants {
            let variant = EvalSettings {
                realism: realism.clone(),
                ..settings.clone()
            };
            all.extend(jobs::plan(
                &onboard,
                &variant,
                &selection,
                Some(name),
                &binary,
                &seconds_of,
            )?);
        }
        all
    } else {
        jobs::plan(&onboard, &settings, &selection, None, &binary, &seconds_of)?
    };
    if args.plan {
        println!("| scene | length m | mean speed m/s | whole s | held-out s |");
        println!("|---|---:|---:|---:|---:|");
        for scene in &selection.scenes {
            let (_, trajectory) = scenes.get(scene)?;
            let (full, held_out) = seconds_of(scene)?;
            println!(
                "| {} | {:.0} | {:.2} | {full:.0} | {held_out:.0} |",
                scene.name(),
                trajectory.length_m(),
                trajectory.length_m() / trajectory.duration_s(),
            );
        }
        let seconds: f64 = all.iter().map(|j| j.seconds).sum();
        println!("{} flights, {seconds:.0} flight-seconds", all.len());
        return Ok(ExitCode::SUCCESS);
    }
    crate::out_dir::prepare(&args.out, "--out")?;

    if args.report_only {
        let (done, exact) = jobs::cached_any_binary(&args.out, &all)?;
        tracing::info!(
            "{} of {} flights in the cache: {exact} flown by this binary with these settings, {} by another binary or with other settings",
            done.len(),
            all.len(),
            done.len() - exact
        );
        let context = report::RunContext {
            settings: &settings,
            selection: &selection,
            settings_path: &args.settings,
            timing: Default::default(),
            flown_seconds: 0.0,
            wall_s: 0.0,
            workers: 0,
            quick: args.quick,
        };
        report::write(&args.out, &done, &context)?;
        report::rotor_figures(&args.out, &all);
        println!(
            "{} of {} flights; wrote {}/eval.md and eval.json",
            done.len(),
            all.len(),
            args.out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let mut done: Vec<CachedFlight> = Vec::new();
    let mut pending: Vec<&Job> = Vec::new();
    for job in &all {
        match jobs::cached(&args.out, job) {
            Some(entry) => done.push(entry),
            None => pending.push(job),
        }
    }
    pending.sort_by(|a, b| b.seconds.total_cmp(&a.seconds));
    let workers = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    tracing::info!(
        "{} flights: {} cached, {} to fly ({:.0} flight-seconds) on {workers} worker(s)",
        all.len(),
        done.len(),
        pending.len(),
        pending.iter().map(|j| j.seconds).sum::<f64>()
    );
    let timing = Timing::default();
    let started = std::time::Instant::now();
    let (flown, failures) = fly_all(&pending, &scenes, &settings, &args.out, workers, &timing)?;
    let wall_s = started.elapsed().as_secs_f64();
    let flown_seconds: f64 = flown.iter().map(|f| f.metrics.duration_s).sum();
    done.extend(flown);

    let context = report::RunContext {
        settings: &settings,
        selection: &selection,
        settings_path: &args.settings,
        timing: timing.summary(),
        flown_seconds,
        wall_s,
        workers,
        quick: args.quick,
    };
    if args.realism_effect {
        let names: Vec<&str> = variants.iter().map(|v| v.0).collect();
        let what = format!(
            "{} over {} ({} part), sensor {}, noise seeds {}",
            selection
                .policies
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(", "),
            selection
                .scenes
                .iter()
                .map(|k| k.name())
                .collect::<Vec<_>>()
                .join(", "),
            selection
                .parts
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(", "),
            selection.sensors.join(", "),
            selection
                .seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        );
        let path = args.out.join("realism.md");
        std::fs::write(&path, realism_effect::markdown(&done, &names, &what))
            .with_context(|| format!("cannot write {}", path.display()))?;
    } else {
        report::write(&args.out, &done, &context)?;
        report::rotor_figures(&args.out, &all);
    }
    println!(
        "{} flights ({} flown now: {:.0} flight-s in {:.0} s, {:.1}x real time); wrote {}/eval.md and eval.json",
        done.len(),
        done.len() - (all.len() - pending.len()),
        flown_seconds,
        wall_s,
        flown_seconds / wall_s.max(1e-9),
        args.out.display()
    );
    if !failures.is_empty() {
        for f in &failures {
            eprintln!("error: {f}");
        }
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

fn select(
    args: &EvalArgs,
    settings: &EvalSettings,
    onboard: &OnboardConfig,
) -> anyhow::Result<Selection> {
    let p = &settings.protocol;
    if let Some(s) = args.seconds {
        if !(s > 0.0 && s.is_finite()) {
            anyhow::bail!("--seconds must be a positive number of seconds, got {s}");
        }
    }
    let pick = |given: &[String], configured: &[String]| -> Vec<String> {
        if given.is_empty() {
            configured.to_vec()
        } else {
            given.to_vec()
        }
    };
    // The realism effect is one scene, one policy, one sensor, whole flights by default.
    let effect = |given: &[String], default: &str| -> Vec<String> {
        if given.is_empty() {
            vec![default.to_string()]
        } else {
            given.to_vec()
        }
    };
    let sensors = if args.realism_effect {
        effect(&args.sensors, "mid360-tilted")
    } else {
        pick(&args.sensors, &p.sensors)
    };
    for s in &sensors {
        aeos_types::SensorModel::preset(s).with_context(|| "--sensors".to_string())?;
    }
    let mut scene_names = if args.realism_effect {
        effect(&args.scenes, "road-tunnel")
    } else {
        pick(&args.scenes, &p.scenes)
    };
    if args.quick && args.scenes.is_empty() {
        scene_names = vec!["road-tunnel".into(), "forest".into()];
    }
    if scene_names == ["none"] {
        scene_names.clear();
    }
    let generated = if scene_names.is_empty() && !args.scenes.is_empty() {
        Vec::new()
    } else {
        crate::commands::sim::scene_kinds(&scene_names).context("--scenes")?
    };
    let mut scenes: Vec<SceneRef> = generated.into_iter().map(SceneRef::Generated).collect();
    let maps: Vec<PathBuf> = if args.realism_effect || args.quick {
        args.maps.clone()
    } else if args.maps.is_empty() {
        p.real_maps.clone()
    } else {
        args.maps.clone()
    };
    for map in maps.iter().filter(|m| m.as_os_str() != "none") {
        if map.exists() {
            scenes.push(SceneRef::Map(map.clone()));
        } else if args.maps.is_empty() {
            tracing::warn!(
                "real map {} not found (../shared/data absent?): its table is left out",
                map.display()
            );
        } else {
            anyhow::bail!("--maps: {}: no such file", map.display());
        }
    }
    let policy_names = if args.realism_effect {
        effect(&args.policies, "mpc")
    } else {
        pick(&args.policies, &p.policies)
    };
    let mut policies: Vec<Policy> = policy_names
        .iter()
        .map(|name| name.parse().map_err(|e| anyhow::anyhow!("--policies: {e}")))
        .collect::<anyhow::Result<_>>()?;
    let mut weights = None;
    if policies.iter().any(|p| NEED_WEIGHTS.contains(p)) {
        match aeos_controller::LoadedWeights::for_config(&onboard.controller) {
            Ok(Some(loaded)) => {
                let bytes = std::fs::read(&loaded.path)
                    .with_context(|| format!("cannot read {}", loaded.path.display()))?;
                tracing::info!(
                    path = %loaded.path.display(),
                    "nn-only and aeos fly these cost-map weights"
                );
                weights = Some(jobs::WeightsChoice {
                    identity: format!("weights {}", sha1_smol::Sha1::from(bytes).digest()),
                    path: Some(loaded.path),
                });
            }
            Ok(None) => {
                tracing::warn!(
                    "[controller] untrained = true: nn-only and aeos fly an untrained network"
                );
                weights = Some(jobs::WeightsChoice {
                    identity: format!("untrained seed {}", onboard.controller.seed),
                    path: None,
                });
            }
            Err(aeos_controller::WeightsError::NotShipped { .. }) => {
                let skipped: Vec<&str> = policies
                    .iter()
                    .filter(|p| NEED_WEIGHTS.contains(p))
                    .map(|p| p.name())
                    .collect();
                tracing::warn!(
                    "no trained weights (none in models/, no [controller] weights): {} not flown, their columns stay empty",
                    skipped.join(", ")
                );
                policies.retain(|p| !NEED_WEIGHTS.contains(p));
            }
            // A refused file must not fill the trained columns with the fallback policy.
            Err(e) => anyhow::bail!("{e}"),
        }
    }
    if policies.is_empty() {
        anyhow::bail!("--policies: nothing to fly");
    }
    let mut seeds = if args.seeds.is_empty() {
        p.noise_seeds.clone()
    } else {
        args.seeds.clone()
    };
    if args.quick && args.seeds.is_empty() {
        seeds.truncate(1);
    }
    let parts = if args.part.is_empty() && args.realism_effect {
        vec![Part::Full]
    } else if args.part.is_empty() {
        vec![Part::Full, Part::HeldOut]
    } else {
        args.part.clone()
    };
    Ok(Selection {
        sensors,
        scenes,
        policies,
        seeds,
        parts,
        seconds: args.seconds.or(args.quick.then_some(20.0)),
        weights,
    })
}

/// Each scene built once from the scene seed and shared by its flights.
struct SceneCache {
    scenes: HashMap<String, (Arc<Scene>, Trajectory)>,
}

impl SceneCache {
    fn load(refs: &[SceneRef], protocol: &settings::Protocol) -> anyhow::Result<Self> {
        let mut scenes = HashMap::new();
        for scene in refs {
            scenes.insert(scene.name(), scene.load(protocol)?);
        }
        Ok(Self { scenes })
    }

    fn get(&self, scene: &SceneRef) -> anyhow::Result<(Arc<Scene>, Trajectory)> {
        self.scenes
            .get(&scene.name())
            .cloned()
            .with_context(|| format!("scene {} was not loaded", scene.name()))
    }
}

/// Threads each flight worker's pool gets: its share of the cores, at least one.
fn worker_threads(workers: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (cores / workers.max(1)).max(1)
}

/// Flies `pending` on `workers` threads; each finished flight is cached at once, so that an
/// interrupted run keeps it. Returns the flights flown and the failures, each named.
fn fly_all(
    pending: &[&Job],
    scenes: &SceneCache,
    settings: &EvalSettings,
    out: &Path,
    workers: usize,
    timing: &Timing,
) -> anyhow::Result<(Vec<CachedFlight>, Vec<String>)> {
    let total_scans = pending.iter().map(|j| (j.seconds * 10.0) as u64).sum();
    let bar = ProgressBar::new(total_scans);
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{bar:30}] {msg} ({elapsed} elapsed, ETA {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let flown = Mutex::new(Vec::new());
    let failures = Mutex::new(Vec::new());
    let started = std::time::Instant::now();
    let message = || {
        let flight_s = bar.position() as f64 / 10.0;
        format!(
            "{}/{} flights, {:.0}/{:.0} flight-s, {:.1} flight-s per s",
            finished.load(Ordering::Relaxed),
            pending.len(),
            flight_s,
            total_scans as f64 / 10.0,
            flight_s / started.elapsed().as_secs_f64().max(1e-3)
        )
    };
    let workers = workers.min(pending.len());
    let threads_per_worker = worker_threads(workers);
    let work = || loop {
        let k = next.fetch_add(1, Ordering::Relaxed);
        let Some(job) = pending.get(k) else { break };
        let result = fly_one(job, scenes, settings, out, timing, &|s| {
            bar.inc((s * 10.0).round() as u64);
        });
        finished.fetch_add(1, Ordering::Relaxed);
        bar.set_message(message());
        match result {
            Ok(entry) => {
                if let Ok(mut f) = flown.lock() {
                    f.push(entry);
                }
            }
            Err(e) => {
                let what = format!(
                    "{} {} {} {} seed {}: {e:#}",
                    job.sensor,
                    job.part.name(),
                    job.scene.name(),
                    job.policy,
                    job.noise_seed
                );
                bar.suspend(|| tracing::error!("{what}"));
                if let Ok(mut f) = failures.lock() {
                    f.push(what);
                }
            }
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                // The LIO's rayon::join from a thread outside any pool hands each half to
                // the global pool and waits; with a worker per core that is a wake-up per
                // split and no parallelism to gain. A pool of the worker's own share of
                // the cores runs the halves where the flight runs.
                match rayon::ThreadPoolBuilder::new()
                    .num_threads(threads_per_worker)
                    .build()
                {
                    Ok(pool) => pool.install(work),
                    Err(e) => {
                        bar.suspend(|| tracing::warn!("a flight worker's thread pool: {e}"));
                        work()
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    let flown = flown.into_inner().unwrap_or_default();
    let failures = failures.into_inner().unwrap_or_default();
    Ok((flown, failures))
}

fn fly_one(
    job: &Job,
    scenes: &SceneCache,
    settings: &EvalSettings,
    out: &Path,
    timing: &Timing,
    progress: &dyn Fn(f64),
) -> anyhow::Result<CachedFlight> {
    let (scene, trajectory) = scenes.get(&job.scene)?;
    let setup = flight::FlightSetup {
        scene,
        trajectory,
        config: job.config.clone(),
        part: job.part,
        train_fraction: settings.protocol.train_fraction,
        divergence: &settings.divergence,
        max_seconds: job.seconds,
    };
    let (metrics, track) = flight::fly(setup, timing, progress)?;
    let dir = job.dir(out);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    flight::write_tracks(&track, &dir)?;
    rotor_figure::write_csv(&track.rotor, &dir.join("rotor.csv"))?;
    let entry = CachedFlight::of(job, metrics);
    std::fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(&entry)?,
    )
    .with_context(|| format!("cannot write {}", dir.join("summary.json").display()))?;
    if let Err(e) = report::trajectory_plot(job, &entry, &track, &dir.join("trajectory.png")) {
        tracing::warn!("{}: trajectory.png not drawn: {e:#}", dir.display());
    }
    jobs::store(out, &entry)?;
    Ok(entry)
}
