//! The evaluation's flights, each with the full configuration it flies and the cache key
//! that configuration and this binary give it.

use std::io::Read;
use std::path::{Path, PathBuf};

use aeos_controller::Policy;
use aeos_pipeline::ClosedLoopConfig;
use aeos_sim::scene::SceneKind;
use aeos_sim::FlightPlan;
use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::flight::{FlightMetrics, Part};
use super::settings::{EvalSettings, Protocol};
use crate::onboard_config::OnboardConfig;

/// A scene of the evaluation: generated from the scene seed, or a real map with a path
/// planned through it.
#[derive(Debug, Clone, PartialEq)]
pub enum SceneRef {
    Generated(SceneKind),
    Map(PathBuf),
}

impl SceneRef {
    /// The kind's name, or the map's file stem.
    pub fn name(&self) -> String {
        match self {
            SceneRef::Generated(kind) => kind.name().to_string(),
            SceneRef::Map(path) => path.file_stem().map_or_else(
                || path.display().to_string(),
                |s| s.to_string_lossy().to_string(),
            ),
        }
    }

    pub fn is_map(&self) -> bool {
        matches!(self, SceneRef::Map(_))
    }

    /// What `protocol` flies in this scene.
    pub fn plan(&self, protocol: &Protocol) -> FlightPlan {
        let seed = protocol.scene_seed;
        match self {
            SceneRef::Generated(kind) => {
                let (human_like, log) = protocol.scene_motion();
                FlightPlan {
                    scene: Some(kind.name().to_string()),
                    motion: log.map(Path::to_path_buf),
                    seed,
                    human_like,
                    ..FlightPlan::default()
                }
            }
            SceneRef::Map(path) => FlightPlan {
                map: Some(path.clone()),
                seed,
                human_like: protocol.maps_human_like(),
                ..FlightPlan::default()
            },
        }
    }

    /// The scene and trajectory that `protocol` flies.
    pub fn load(
        &self,
        protocol: &Protocol,
    ) -> anyhow::Result<(
        std::sync::Arc<aeos_sim::scene::Scene>,
        aeos_sim::motion::Trajectory,
    )> {
        self.plan(protocol)
            .load()
            .with_context(|| format!("scene {} (seed {})", self.name(), protocol.scene_seed))
    }

    /// What the flight depends on: the kind, or the map file's SHA-1.
    fn identity(&self) -> anyhow::Result<String> {
        match self {
            SceneRef::Generated(kind) => Ok(format!("{kind:?}")),
            SceneRef::Map(path) => {
                let bytes = std::fs::read(path)
                    .with_context(|| format!("cannot read the map {}", path.display()))?;
                Ok(format!("map {}", sha1_smol::Sha1::from(bytes).digest()))
            }
        }
    }
}

/// One flight of the evaluation.
#[derive(Debug, Clone)]
pub struct Job {
    /// The realism variant of a realism-effect run (`None` in the evaluation proper).
    pub variant: Option<String>,
    pub sensor: String,
    pub scene: SceneRef,
    pub policy: Policy,
    pub noise_seed: u64,
    pub part: Part,
    pub config: ClosedLoopConfig,
    /// SHA-1 of the code's version and everything the flight depends on.
    pub key: String,
    /// Expected flight-seconds, for the progress bar.
    pub seconds: f64,
}

impl Job {
    /// `flights/<sensor>/<part>/<scene>/<policy>/seed<k>`.
    pub fn dir(&self, out: &Path) -> PathBuf {
        let root = match &self.variant {
            None => out.join("flights"),
            Some(v) => out.join("realism").join(v),
        };
        root.join(&self.sensor)
            .join(self.part.name())
            .join(self.scene.name())
            .join(self.policy.name())
            .join(format!("seed{}", self.noise_seed))
    }
}

/// A finished flight as the cache keeps it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CachedFlight {
    pub key: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    pub sensor: String,
    pub scene: String,
    pub policy: String,
    pub noise_seed: u64,
    pub part: Part,
    pub metrics: FlightMetrics,
}

impl CachedFlight {
    pub fn of(job: &Job, metrics: FlightMetrics) -> Self {
        Self {
            key: job.key.clone(),
            variant: job.variant.clone(),
            sensor: job.sensor.clone(),
            scene: job.scene.name(),
            policy: job.policy.name().to_string(),
            noise_seed: job.noise_seed,
            part: job.part,
            metrics,
        }
    }
}

pub fn cache_path(out: &Path, key: &str) -> PathBuf {
    out.join("cache").join(format!("{key}.json"))
}

/// The cached result of `job`: `None` when not flown yet; a corrupt entry is reported and
/// flown again.
pub fn cached(out: &Path, job: &Job) -> Option<CachedFlight> {
    let path = cache_path(out, &job.key);
    let text = std::fs::read_to_string(&path).ok()?;
    match serde_json::from_str::<CachedFlight>(&text) {
        Ok(entry) if entry.key == job.key => Some(entry),
        Ok(_) => {
            tracing::warn!(
                "{}: holds another flight's result; flying it again",
                path.display()
            );
            None
        }
        Err(e) => {
            tracing::warn!(
                "{}: corrupt cache entry ({e}); flying it again",
                path.display()
            );
            None
        }
    }
}

/// The cached entry of each of `jobs`: the one under the job's own key (this binary, these
/// settings) if there is one, else the newest entry of any binary matched by sensor, scene,
/// policy, noise seed, part and variant (whatever settings it was flown with). Unreadable
/// entries are reported and skipped.
/// Returns the entries and how many were under their job's own key.
pub fn cached_any_binary(out: &Path, jobs: &[Job]) -> anyhow::Result<(Vec<CachedFlight>, usize)> {
    let dir = out.join("cache");
    let mut entries: Vec<(std::time::SystemTime, CachedFlight)> = Vec::new();
    let listing =
        std::fs::read_dir(&dir).with_context(|| format!("cannot read {}", dir.display()))?;
    for item in listing {
        let path = item?.path();
        if path.extension().is_none_or(|e| e != "json") {
            continue;
        }
        let modified = std::fs::metadata(&path)?.modified()?;
        match std::fs::read_to_string(&path)
            .map_err(anyhow::Error::from)
            .and_then(|t| Ok(serde_json::from_str::<CachedFlight>(&t)?))
        {
            Ok(entry) => entries.push((modified, entry)),
            Err(e) => tracing::warn!("{}: skipped ({e})", path.display()),
        }
    }
    entries.sort_by_key(|e| std::cmp::Reverse(e.0));
    let mut picked = Vec::new();
    let mut exact_count = 0;
    for job in jobs {
        if let Some(exact) = cached(out, job) {
            picked.push(exact);
            exact_count += 1;
            continue;
        }
        let found = entries.iter().find(|(_, e)| {
            e.sensor == job.sensor
                && e.scene == job.scene.name()
                && e.policy == job.policy.name()
                && e.noise_seed == job.noise_seed
                && e.part == job.part
                && e.variant == job.variant
        });
        if let Some((_, entry)) = found {
            picked.push(entry.clone());
        }
    }
    Ok((picked, exact_count))
}

/// Writes the entry through a temporary file, so that an interrupted run leaves no half
/// entry.
pub fn store(out: &Path, entry: &CachedFlight) -> anyhow::Result<()> {
    let path = cache_path(out, &entry.key);
    let dir = out.join("cache");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let partial = path.with_extension("json.partial");
    std::fs::write(&partial, serde_json::to_string_pretty(entry)?)
        .with_context(|| format!("cannot write {}", partial.display()))?;
    std::fs::rename(&partial, &path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// The code's version in the cache key: the git commit the binary was built from, or,
/// when the working tree had changes (or there was no git), the SHA-1 of the binary itself.
/// A rebuild of the same commit reuses the cache; any change of code flies again.
///
/// Taken once per process, so that a run that outlives a rebuild of its binary keeps the
/// version it started with.
pub fn code_version() -> anyhow::Result<String> {
    static VERSION: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    if let Some(version) = VERSION.get() {
        return Ok(version.clone());
    }
    let commit = env!("AEOS_SOURCE_COMMIT");
    let version = if !commit.is_empty() && env!("AEOS_SOURCE_DIRTY") == "0" {
        format!("commit {commit}")
    } else {
        format!("binary {}", binary_digest()?)
    };
    Ok(VERSION.get_or_init(|| version).clone())
}

fn binary_digest() -> anyhow::Result<String> {
    // /proc/self/exe opens the running binary even after a rebuild has replaced the file
    // at its path; the path is the fallback elsewhere.
    let exe = std::env::current_exe().context("cannot find this binary")?;
    let mut file = std::fs::File::open("/proc/self/exe")
        .or_else(|_| std::fs::File::open(&exe))
        .with_context(|| format!("cannot read {}", exe.display()))?;
    let mut hasher = sha1_smol::Sha1::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = file
            .read(&mut buf)
            .with_context(|| format!("cannot read {}", exe.display()))?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hasher.digest().to_string())
}

/// What a run was asked for, after the command line has narrowed the settings.
pub struct Selection {
    pub sensors: Vec<String>,
    pub scenes: Vec<SceneRef>,
    pub policies: Vec<Policy>,
    pub seeds: Vec<u64>,
    pub parts: Vec<Part>,
    /// `Some(s)`: fly only the first `s` seconds of each part (`--quick`).
    pub seconds: Option<f64>,
    /// The cost map nn-only and aeos fly (`None` when neither is flown).
    pub weights: Option<WeightsChoice>,
}

/// A cost map for the policies that use the network.
#[derive(Debug, Clone)]
pub struct WeightsChoice {
    /// The file (`None`: the untrained network).
    pub path: Option<PathBuf>,
    /// What the flights depend on: the file's SHA-1, or the untrained network's seed.
    pub identity: String,
}

/// Every flight of `selection`, its configuration and its key. The scenes are loaded to
/// learn each part's length.
pub fn plan(
    onboard: &OnboardConfig,
    settings: &EvalSettings,
    selection: &Selection,
    variant: Option<&str>,
    binary: &str,
    scene_seconds: &dyn Fn(&SceneRef) -> anyhow::Result<(f64, f64)>,
) -> anyhow::Result<Vec<Job>> {
    let mut jobs = Vec::new();
    let motion = settings.protocol.motion_identity()?;
    for sensor_name in &selection.sensors {
        let sensor = aeos_types::SensorModel::preset(sensor_name)
            .with_context(|| format!("sensor {sensor_name:?}"))?;
        for scene in &selection.scenes {
            let (full_s, held_out_s) = scene_seconds(scene)?;
            let identity = scene.identity()?;
            for &policy in &selection.policies {
                let mut config = crate::commands::fly::closed_loop_config(
                    onboard,
                    sensor.clone(),
                    policy,
                    settings.protocol.initial_rotor_speed,
                )?;
                config.sim.realism = settings.realism.clone();
                if let Some(active) = config.active.as_mut() {
                    // The evaluation keeps only the commands and the poses.
                    active.skip_unread_stages = true;
                }
                let mut weights = "";
                if let (true, Some(choice), Some(active)) = (
                    policy.uses_network(),
                    &selection.weights,
                    config.active.as_mut(),
                ) {
                    active.controller.weights = choice.path.clone();
                    active.controller.untrained = choice.path.is_none();
                    weights = &choice.identity;
                }
                for &noise_seed in &selection.seeds {
                    config.sim.seed = noise_seed;
                    for &part in &selection.parts {
                        let seconds = match part {
                            Part::Full => full_s,
                            Part::HeldOut => held_out_s,
                        };
                        let seconds = selection.seconds.map_or(seconds, |s| s.min(seconds));
                        let description = format!(
                            "{binary}\n{variant:?}\n{identity} scene seed {} motion {}\n{part:?} train fraction {:?} seconds {:?}\n{:?}\n{config:?}{weights}",
                            settings.protocol.scene_seed,
                            motion,
                            settings.protocol.train_fraction,
                            selection.seconds,
                            settings.divergence,
                        );
                        jobs.push(Job {
                            variant: variant.map(str::to_string),
                            sensor: sensor_name.clone(),
                            scene: scene.clone(),
                            policy,
                            noise_seed,
                            part,
                            config: config.clone(),
                            key: sha1_smol::Sha1::from(description).digest().to_string(),
                            seconds,
                        });
                    }
                }
            }
        }
    }
    Ok(jobs)
}
