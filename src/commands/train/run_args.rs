//! The settings that define a training run, kept in `DIR/args.json` when it starts, so that
//! `--resume DIR` goes on with them without the flags given again.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::TrainArgs;

const FILE: &str = "args.json";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunArgs {
    scenes: Vec<String>,
    sensor: String,
    steps: u64,
    envs: usize,
    seed: u64,
    steps_per_update: usize,
    episode_s: f64,
    settings: PathBuf,
    config: Option<PathBuf>,
    learning_rate: f64,
    epochs: usize,
    #[serde(default = "default_heldout_every")]
    heldout_every: u64,
    #[serde(default = "default_heldout_s")]
    heldout_s: f64,
    /// Absent in runs kept before correlated exploration: white noise.
    #[serde(default)]
    exploration_correlation_s: f64,
}

/// A run kept before the held-out judgement was: it gets the defaults.
fn default_heldout_every() -> u64 {
    25
}

fn default_heldout_s() -> f64 {
    60.0
}

impl RunArgs {
    pub fn of(a: &TrainArgs) -> Self {
        Self {
            scenes: a.scenes.clone(),
            sensor: a.sensor.clone(),
            steps: a.steps,
            envs: a.envs,
            seed: a.seed,
            steps_per_update: a.steps_per_update,
            episode_s: a.episode_s,
            settings: a.settings.clone(),
            config: a.config.clone(),
            learning_rate: a.learning_rate,
            epochs: a.epochs,
            heldout_every: a.heldout_every,
            heldout_s: a.heldout_s,
            exploration_correlation_s: a.exploration_correlation_s,
        }
    }

    pub fn apply(self, a: &mut TrainArgs) {
        a.scenes = self.scenes;
        a.sensor = self.sensor;
        a.steps = self.steps;
        a.envs = self.envs;
        a.seed = self.seed;
        a.steps_per_update = self.steps_per_update;
        a.episode_s = self.episode_s;
        a.settings = self.settings;
        a.config = self.config;
        a.learning_rate = self.learning_rate;
        a.epochs = self.epochs;
        a.heldout_every = self.heldout_every;
        a.heldout_s = self.heldout_s;
        a.exploration_correlation_s = self.exploration_correlation_s;
    }

    /// The run's settings, or None for a run started before they were kept.
    pub fn load(dir: &Path) -> anyhow::Result<Option<Self>> {
        let path = dir.join(FILE);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text)
                .map(Some)
                .with_context(|| format!("{}: not the settings of a run", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }

    pub fn save(&self, dir: &Path) -> anyhow::Result<()> {
        let path = dir.join(FILE);
        std::fs::write(&path, serde_json::to_string_pretty(self)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))
    }
}
