//! `config/onboard.toml`: which services `aeos up` runs and how each stage is set.

use std::path::{Path, PathBuf};

use aeos_ingest::IngestConfig;
use anyhow::Context;
use serde::{Deserialize, Serialize};

/// The whole onboard configuration. Every section and field is optional; what is left out
/// takes the documented default.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OnboardConfig {
    pub supervisor: SupervisorConfig,
    /// Services started by `aeos up`, in order (default: `ingest`).
    pub services: Vec<ServiceEntry>,
    /// The LiDAR and its mounting, for every stage that needs it (default: the Mid-360
    /// preset).
    pub sensor: aeos_types::SensorSettings,
    pub ingest: IngestConfig,
    pub lio: aeos_lio::settings::LioSettings,
    pub panorama: aeos_panorama::PanoramaConfig,
    pub uncertainty: aeos_uncertainty::UncertaintyConfig,
    pub controller: aeos_controller::ControllerConfig,
    pub sim: crate::services::sim::SimServiceConfig,
    /// The Mid-360 driver (`aeos service livox`), and the simulator's `livox-udp` output.
    pub livox: aeos_livox::LivoxConfig,
    /// Odometry to the autopilot (`aeos service mavlink`).
    pub mavlink: aeos_mavlink::MavlinkServiceConfig,
    /// The rotor's microcontroller over serial (`aeos service rotor`).
    pub rotor: aeos_rotor::RotorServiceConfig,
}

/// How `aeos up` keeps its services running.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SupervisorConfig {
    /// Seconds between status lines (default 1.0).
    pub status_period_s: f64,
    /// First restart delay after a crash, doubled per crash in a row (default 200 ms).
    pub restart_backoff_initial_ms: u64,
    /// Longest restart delay (default 5000 ms).
    pub restart_backoff_max_ms: u64,
    /// A service that ran this long is stable again: its backoff starts over (default 10 s).
    pub stable_after_s: f64,
    /// Time given to services to stop after SIGTERM before SIGKILL (default 3000 ms).
    pub stop_timeout_ms: u64,
    /// While the services run, idle CPUs are held to at most this wake-up latency
    /// through the kernel's PM QoS request, `/dev/cpu_dma_latency` (default 0 us: no deep
    /// idle state; costs power). Where the kernel has no cpuidle driver and would ignore
    /// the request, 0 us is held by a SCHED_IDLE poller per core. Negative: the idle states
    /// are left alone.
    pub max_cpu_wake_latency_us: i64,
    /// The LIO's two worker threads each pinned to its own core of those the process may
    /// use, so that the halves of its splits run at once (default true; the scheduler
    /// otherwise often wakes the helper on the core of the thread that woke it).
    pub pin_lio_threads: bool,
    /// The stages and the hardware drivers run on SCHED_FIFO at this priority where the
    /// system permits it (default 50, the priority the systemd unit gives `aeos up`; 0:
    /// normal priority; 0-99), so that a scan is not kept waiting behind other work. Where
    /// it is not permitted, a warning names the fix (see `aeos doctor`).
    pub realtime_priority: u8,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            status_period_s: 1.0,
            restart_backoff_initial_ms: 200,
            restart_backoff_max_ms: 5000,
            stable_after_s: 10.0,
            stop_timeout_ms: 3000,
            max_cpu_wake_latency_us: 0,
            pin_lio_threads: true,
            realtime_priority: 50,
        }
    }
}

impl SupervisorConfig {
    /// Each setting against its valid range, the field named (`inf` and `1e300` seconds
    /// panicked `aeos up`; a backoff of years was accepted).
    pub fn validate(&self) -> anyhow::Result<()> {
        let seconds = [
            ("status_period_s", self.status_period_s, 0.05, 3600.0),
            ("stable_after_s", self.stable_after_s, 0.0, 86_400.0),
        ];
        for (field, value, min, max) in seconds {
            anyhow::ensure!(
                value.is_finite() && (min..=max).contains(&value),
                "supervisor.{field} = {value} is outside its valid range [{min}, {max}] s"
            );
        }
        let millis = [
            (
                "restart_backoff_initial_ms",
                self.restart_backoff_initial_ms,
                1,
                600_000,
            ),
            (
                "restart_backoff_max_ms",
                self.restart_backoff_max_ms,
                1,
                600_000,
            ),
            ("stop_timeout_ms", self.stop_timeout_ms, 1, 600_000),
        ];
        for (field, value, min, max) in millis {
            anyhow::ensure!(
                (min..=max).contains(&value),
                "supervisor.{field} = {value} is outside its valid range [{min}, {max}] ms"
            );
        }
        anyhow::ensure!(
            self.restart_backoff_max_ms >= self.restart_backoff_initial_ms,
            "supervisor.restart_backoff_max_ms = {} is below restart_backoff_initial_ms = {}",
            self.restart_backoff_max_ms,
            self.restart_backoff_initial_ms
        );
        anyhow::ensure!(
            self.realtime_priority <= 99,
            "supervisor.realtime_priority = {} is outside its valid range [0, 99] (0: normal priority)",
            self.realtime_priority
        );
        anyhow::ensure!(
            self.max_cpu_wake_latency_us <= 1_000_000,
            "supervisor.max_cpu_wake_latency_us = {} is above 1,000,000 us (negative leaves the idle states alone)",
            self.max_cpu_wake_latency_us
        );
        Ok(())
    }
}

/// One supervised process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceEntry {
    pub name: String,
    /// Arguments of `aeos` for this process (default: `service <name>` with this config).
    #[serde(default)]
    pub args: Option<Vec<String>>,
    /// When this service exits with success, the whole run stops (a finite flight); by
    /// default any exit is a crash and the service is restarted.
    #[serde(default)]
    pub finishes_run: bool,
}

impl OnboardConfig {
    /// A `[[services]]` entry without `args` runs `aeos service NAME`, so its name must be a
    /// service; otherwise it would fail at once and be restarted for ever.
    pub fn validate_services(&self) -> anyhow::Result<()> {
        use clap::ValueEnum;
        for (index, entry) in self.services.iter().enumerate() {
            if entry.args.is_none()
                && crate::commands::ServiceName::from_str(&entry.name, false).is_err()
            {
                let known: Vec<String> = crate::commands::ServiceName::value_variants()
                    .iter()
                    .filter_map(|v| v.to_possible_value().map(|p| p.get_name().to_string()))
                    .collect();
                anyhow::bail!(
                    "[[services]] entry {} has name {:?}, which is no service ({}); give it `args` to run something else",
                    index + 1,
                    entry.name,
                    known.join(", ")
                );
            }
        }
        Ok(())
    }

    /// The sections of the links to the sensor and the autopilot, each field in its range.
    pub fn validate_edges(&self) -> anyhow::Result<()> {
        self.livox.validate()?;
        self.mavlink.validate().context("[mavlink]")?;
        self.rotor.validate().context("[rotor]")?;
        Ok(())
    }

    /// The sections a lockstep flight does not read that differ from their defaults: the
    /// supervisor and its services (no processes) and `[sim]` (the flight's flags choose the
    /// scene).
    pub fn set_but_ignored_by_lockstep(&self) -> Vec<&'static str> {
        let default = Self::default();
        let implicit = self.services.len() == 1
            && self.services[0].name == "ingest"
            && self.services[0].args.is_none();
        let mut ignored = Vec::new();
        if self.supervisor != default.supervisor {
            ignored.push("[supervisor]");
        }
        if !self.services.is_empty() && !implicit {
            ignored.push("[[services]]");
        }
        if self.sim != default.sim {
            ignored.push("[sim]");
        }
        if self.livox != default.livox {
            ignored.push("[livox]");
        }
        if self.mavlink != default.mavlink {
            ignored.push("[mavlink]");
        }
        if self.rotor != default.rotor {
            ignored.push("[rotor]");
        }
        ignored
    }

    /// The sensor model of `[sensor]`.
    pub fn sensor_model(&self) -> anyhow::Result<aeos_types::SensorModel> {
        self.sensor.to_model().context("[sensor]")
    }

    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the configuration {}", path.display()))?;
        let mut config: OnboardConfig = toml::from_str(&text)
            .with_context(|| format!("invalid configuration {}", path.display()))?;
        config
            .supervisor
            .validate()
            .with_context(|| format!("invalid configuration {}", path.display()))?;
        config
            .validate_services()
            .with_context(|| format!("invalid configuration {}", path.display()))?;
        config
            .validate_edges()
            .with_context(|| format!("invalid configuration {}", path.display()))?;
        if config.services.is_empty() {
            config.services.push(ServiceEntry {
                name: "ingest".to_string(),
                args: None,
                finishes_run: false,
            });
        }
        Ok(config)
    }

    /// The configuration file given, else `config/onboard.toml` if present, else defaults.
    pub fn load_or_default(path: Option<&Path>) -> anyhow::Result<(Self, Option<PathBuf>)> {
        match path {
            Some(path) => Ok((Self::load(path)?, Some(path.to_path_buf()))),
            None => {
                let local = PathBuf::from("config/onboard.toml");
                if local.exists() {
                    Ok((Self::load(&local)?, Some(local)))
                } else {
                    let mut config = Self::default();
                    config.services.push(ServiceEntry {
                        name: "ingest".to_string(),
                        args: None,
                        finishes_run: false,
                    });
                    Ok((config, None))
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_realtime_priority_above_99_is_refused_by_name() {
        let mut supervisor = SupervisorConfig {
            realtime_priority: 100,
            ..SupervisorConfig::default()
        };
        let error = supervisor.validate().unwrap_err().to_string();
        assert!(error.contains("realtime_priority = 100"), "{error}");
        supervisor.realtime_priority = 0;
        supervisor.validate().unwrap();
    }

    #[test]
    fn sections_a_lockstep_flight_ignores_are_named() {
        let shipped = OnboardConfig::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/config/onboard.toml"
        )))
        .unwrap();
        assert!(shipped.set_but_ignored_by_lockstep().is_empty());
        let mut changed = shipped.clone();
        changed.supervisor.stop_timeout_ms = 10;
        changed.sim.scene = "forest".into();
        assert_eq!(
            changed.set_but_ignored_by_lockstep(),
            ["[supervisor]", "[sim]"]
        );
    }

    #[test]
    fn the_deploy_profile_starts_the_drivers_the_stages_the_autopilot_link_and_the_recorder() {
        let deploy = OnboardConfig::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/config/deploy.toml"
        )))
        .unwrap();
        let names: Vec<&str> = deploy.services.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "livox",
                "rotor",
                "ingest",
                "lio",
                "panorama",
                "uncertainty",
                "controller",
                "mavlink",
                "record"
            ]
        );
        assert!(deploy.services[8]
            .args
            .as_ref()
            .is_some_and(|a| a.contains(&"--out-dir".to_string())));
    }

    #[test]
    fn an_unknown_service_name_is_refused_at_load() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("onboard.toml");
        std::fs::write(&path, "[[services]]\nname = \"lidr\"\n").unwrap();
        let err = format!("{:#}", OnboardConfig::load(&path).unwrap_err());
        assert!(
            err.contains("entry 1 has name \"lidr\"") && err.contains("ingest, lio"),
            "{err}"
        );
        std::fs::write(
            &path,
            "[[services]]\nname = \"recorder\"\nargs = [\"record\"]\n[[services]]\nname = \"lio\"\n",
        )
        .unwrap();
        assert_eq!(OnboardConfig::load(&path).unwrap().services.len(), 2);
    }

    #[test]
    fn supervisor_settings_outside_their_range_are_named() {
        let dir = tempfile::tempdir().expect("tempdir");
        for (line, field) in [
            ("status_period_s = inf", "status_period_s"),
            ("stable_after_s = 1e300", "stable_after_s"),
            (
                "restart_backoff_max_ms = 9223372036854775807",
                "restart_backoff_max_ms",
            ),
        ] {
            let path = dir.path().join("bad.toml");
            std::fs::write(&path, format!("[supervisor]\n{line}\n")).expect("write");
            let error = format!("{:#}", OnboardConfig::load(&path).expect_err(line));
            assert!(
                error.contains(field) && error.contains("bad.toml"),
                "{error}"
            );
        }
        assert!(SupervisorConfig::default().validate().is_ok());
    }

    /// The shipped file documents the defaults: parsing it gives the built-in values.
    #[test]
    fn shipped_onboard_toml_holds_the_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/onboard.toml");
        let shipped = OnboardConfig::load(&path).expect("config/onboard.toml parses");
        let defaults = OnboardConfig::default();
        assert_eq!(shipped.supervisor, defaults.supervisor);
        assert_eq!(shipped.ingest, defaults.ingest);
        assert_eq!(shipped.lio, defaults.lio);
        assert_eq!(shipped.panorama, defaults.panorama);
        assert_eq!(shipped.uncertainty, defaults.uncertainty);
        assert_eq!(shipped.controller, defaults.controller);
        assert_eq!(shipped.sim, defaults.sim);
    }
}
