//! `config/eval.toml`: the evaluation's protocol, fixed before any policy is compared.

use std::path::Path;

use aeos_sim::Realism;
use anyhow::Context;
use serde::{Deserialize, Serialize};

/// The whole evaluation configuration. Every field is optional; what is left out takes the
/// documented default (`config/eval.toml` states them all, with their sources).
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalSettings {
    pub protocol: Protocol,
    pub divergence: Divergence,
    /// The imperfections of real hardware the simulator flies (default: none).
    pub realism: Realism,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct Protocol {
    /// The seed of every scene's geometry, the same for every policy and noise seed
    /// (default 1).
    pub scene_seed: u64,
    /// Seeds of the sensor and IMU noise (default 1, 2, 3).
    pub noise_seeds: Vec<u64>,
    /// The first this fraction of each trajectory, by length, is the training part; the
    /// rest is held out (default 0.4, the paper's).
    pub train_fraction: f64,
    /// Rotor speed before the controller's first command, rad/s (default 8, as `aeos fly`).
    pub initial_rotor_speed: f64,
    /// How each scene's path is flown (default human-like).
    pub motion: Motion,
    /// The logged flight (TUM: t x y z qx qy qz qw) whose speed over time `motion =
    /// "logged"` flies along each generated scene's path, for example a real UAV's in
    /// `../shared/data/trajectories/ctu_*.txt` (default none).
    pub motion_log: Option<std::path::PathBuf>,
    pub scenes: Vec<String>,
    /// Real maps flown along paths planned through them, reported in a table of their own.
    pub real_maps: Vec<std::path::PathBuf>,
    pub policies: Vec<String>,
    pub sensors: Vec<String>,
}

impl Default for Protocol {
    fn default() -> Self {
        Self {
            scene_seed: 1,
            noise_seeds: vec![1, 2, 3],
            train_fraction: 0.4,
            initial_rotor_speed: 8.0,
            motion: Motion::HumanLike,
            motion_log: None,
            scenes: Vec::new(),
            real_maps: Vec::new(),
            policies: super::tables::COLUMNS.map(String::from).to_vec(),
            sensors: ["mid360-tilted", "narrow70"].map(String::from).to_vec(),
        }
    }
}

/// How a scene's path is flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Motion {
    /// One cruise speed, the nose on the path.
    Cruise,
    /// As a pilot flies: speed changes, hovers, looking around (`aeos_sim::motion::human_like`).
    HumanLike,
    /// At the speed over time of `motion_log`, the nose on the path; a flight ends where
    /// the log or the path does. Real maps have no such path and are flown human-like.
    Logged,
}

impl Protocol {
    /// Whether a generated scene is flown human-like, and the log whose speed it is flown
    /// at instead.
    pub fn scene_motion(&self) -> (bool, Option<&Path>) {
        match self.motion {
            Motion::Cruise => (false, None),
            Motion::HumanLike => (true, None),
            Motion::Logged => (false, self.motion_log.as_deref()),
        }
    }

    /// Real maps are flown human-like unless the protocol cruises.
    pub fn maps_human_like(&self) -> bool {
        self.motion != Motion::Cruise
    }

    /// What the flights' motion depends on, for the cache key: the mode, and for a log the
    /// SHA-1 of its contents.
    pub fn motion_identity(&self) -> anyhow::Result<String> {
        match (&self.motion, &self.motion_log) {
            (Motion::Logged, Some(log)) => {
                let bytes = std::fs::read(log).with_context(|| {
                    format!("protocol.motion_log: cannot read {}", log.display())
                })?;
                Ok(format!("Logged {}", sha1_smol::Sha1::from(bytes).digest()))
            }
            (motion, _) => Ok(format!("{motion:?}")),
        }
    }

    /// The motion as the report states it.
    pub fn motion_description(&self) -> String {
        match (&self.motion, &self.motion_log) {
            (Motion::Cruise, _) => "cruise: one speed, the nose on the path".into(),
            (Motion::HumanLike, _) => {
                "human-like (`PilotStyle::default()`): speed changes, hovers, the nose looking around".into()
            }
            (Motion::Logged, log) => format!(
                "the speed over time of the logged flight {}, the nose on the path (real maps: human-like)",
                log.as_deref().map_or("(none)".into(), |l| l.display().to_string())
            ),
        }
    }
}

/// When a flight counts as diverged: its estimate, aligned at the first pose, is at some
/// time further from the truth than `error_m` plus `error_fraction` of the distance flown
/// up to then. Diverged flights stay in every mean.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct Divergence {
    /// Default 5 m.
    pub error_m: f64,
    /// Default 0.10 (10 % of the distance flown).
    pub error_fraction: f64,
}

impl Default for Divergence {
    fn default() -> Self {
        Self {
            error_m: 5.0,
            error_fraction: 0.10,
        }
    }
}

impl EvalSettings {
    /// Reads and checks `path`; every problem names its field.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let settings: EvalSettings =
            toml::from_str(&text).with_context(|| format!("invalid {}", path.display()))?;
        settings
            .validate()
            .with_context(|| format!("invalid {}", path.display()))?;
        Ok(settings)
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        let p = &self.protocol;
        if !(p.train_fraction > 0.0 && p.train_fraction < 1.0) {
            anyhow::bail!(
                "protocol.train_fraction must be strictly between 0 and 1, got {}",
                p.train_fraction
            );
        }
        if p.noise_seeds.is_empty() {
            anyhow::bail!("protocol.noise_seeds: give at least one seed");
        }
        match (p.motion, &p.motion_log) {
            (Motion::Logged, None) => anyhow::bail!(
                "protocol.motion = \"logged\" needs protocol.motion_log, the TUM file of the flight to follow"
            ),
            (Motion::Logged, Some(log)) if !log.is_file() => anyhow::bail!(
                "protocol.motion_log: {} is not a file",
                log.display()
            ),
            (Motion::Cruise | Motion::HumanLike, Some(log)) => anyhow::bail!(
                "protocol.motion_log ({}) is set but protocol.motion is {:?}: set motion = \"logged\" to fly it",
                log.display(),
                p.motion
            ),
            _ => {}
        }
        if !(p.initial_rotor_speed.is_finite()) {
            anyhow::bail!(
                "protocol.initial_rotor_speed must be finite, got {}",
                p.initial_rotor_speed
            );
        }
        let d = &self.divergence;
        if !(d.error_m > 0.0 && d.error_m.is_finite()) {
            anyhow::bail!("divergence.error_m must be positive, got {}", d.error_m);
        }
        if !(d.error_fraction >= 0.0 && d.error_fraction.is_finite()) {
            anyhow::bail!(
                "divergence.error_fraction must be >= 0, got {}",
                d.error_fraction
            );
        }
        self.realism
            .validate()
            .map_err(|e| anyhow::anyhow!("realism.{e}"))?;
        Ok(())
    }
}
