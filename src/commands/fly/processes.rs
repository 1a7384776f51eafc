//! `aeos fly` through the process pipeline: an onboard configuration for this flight, run
//! under the supervisor with the recorder writing the log.

use std::path::Path;

use aeos_bus::BusConfig;
use anyhow::Context;
use indicatif::ProgressBar;

use crate::onboard_config::OnboardConfig;
use crate::supervisor::{run_with, Progress, StatusTable};

/// Topics `aeos fly` records: enough to evaluate, plot and view the flight.
pub const RECORDED_TOPICS: &str =
    "sim/ground_truth,encoder,lio/odometry,lio/registered,control/uncertainty,control/motor";

/// The onboard stages in data-flow order.
pub const STAGES: [&str; 5] = ["ingest", "lio", "panorama", "uncertainty", "controller"];

/// One `[[services]]` entry: `args` default to `service NAME`.
pub fn service_entry(name: &str, args: Option<&[String]>, finishes_run: bool) -> toml::Value {
    let mut entry = toml::Table::new();
    entry.insert("name".into(), name.into());
    if let Some(args) = args {
        let args = args.iter().map(|a| toml::Value::from(a.as_str())).collect();
        entry.insert("args".into(), toml::Value::Array(args));
    }
    if finishes_run {
        entry.insert("finishes_run".into(), true.into());
    }
    toml::Value::Table(entry)
}

pub struct ProcessFlight<'a> {
    /// The user's onboard configuration (or the defaults), as TOML.
    pub base: toml::Table,
    pub scene: &'a str,
    /// `--sensor`: a preset in place of the configuration's `[sensor]`.
    pub sensor: Option<&'a str>,
    pub policy: &'a str,
    pub seed: u64,
    pub duration_s: f64,
    pub initial_rotor_speed: f64,
    /// `--map`, `--trajectory`, `--motion`: checked to exist, made absolute.
    pub map: Option<std::path::PathBuf>,
    pub trajectory: Option<std::path::PathBuf>,
    pub motion: Option<std::path::PathBuf>,
    pub human_like: bool,
}

/// Writes `DIR/onboard.toml` for the flight and runs it; `log` is the recorder's output.
pub fn fly(
    setup: ProcessFlight<'_>,
    out: &Path,
    log: &Path,
    bar: &ProgressBar,
) -> anyhow::Result<Vec<crate::supervisor::Fault>> {
    let mut table = setup.base;
    let record = [
        "record".to_string(),
        "--out".to_string(),
        log.display().to_string(),
        "--topics".to_string(),
        RECORDED_TOPICS.to_string(),
        "--config".to_string(),
        out.join("onboard.toml").display().to_string(),
    ];
    let section = |table: &mut toml::Table, name: &str| -> anyhow::Result<toml::Table> {
        match table.remove(name) {
            None => Ok(toml::Table::new()),
            Some(toml::Value::Table(t)) => Ok(t),
            Some(_) => anyhow::bail!("[{name}] in the configuration is not a table"),
        }
    };
    // `[sim] output = "livox-udp"`: the sensor data goes through the Mid-360 driver.
    let through_livox = table
        .get("sim")
        .and_then(|sim| sim.get("output"))
        .and_then(|output| output.as_str())
        == Some("livox-udp");
    // `[sim] rotor_link = PATH`: the commands go through `aeos service rotor` and the serial
    // line to the simulated MCU; the simulator keeps publishing the encoder.
    let rotor_link = table
        .get("sim")
        .and_then(|sim| sim.get("rotor_link"))
        .and_then(|path| path.as_str())
        .map(str::to_string);
    if let Some(link) = &rotor_link {
        let mut rotor = section(&mut table, "rotor")?;
        rotor.insert("port".into(), link.as_str().into());
        rotor.insert("publish_samples".into(), false.into());
        table.insert("rotor".into(), rotor.into());
    }
    let services: Vec<toml::Value> = std::iter::once(service_entry("sim", None, true))
        .chain(STAGES.iter().map(|name| service_entry(name, None, false)))
        .chain(through_livox.then(|| service_entry("livox", None, false)))
        .chain(
            rotor_link
                .is_some()
                .then(|| service_entry("rotor", None, false)),
        )
        .chain(std::iter::once(service_entry(
            "record",
            Some(&record),
            false,
        )))
        .collect();
    table.insert("services".into(), toml::Value::Array(services));
    let mut sim = section(&mut table, "sim")?;
    sim.insert("scene".into(), setup.scene.into());
    sim.insert("seed".into(), (setup.seed as i64).into());
    sim.insert("human_like".into(), setup.human_like.into());
    sim.insert("duration_s".into(), setup.duration_s.into());
    sim.insert(
        "initial_rotor_speed".into(),
        setup.initial_rotor_speed.into(),
    );
    let files = [
        ("map", &setup.map),
        ("trajectory", &setup.trajectory),
        ("motion", &setup.motion),
    ];
    for (key, file) in files {
        if let Some(file) = file {
            // The simulator process would only crash and be restarted on a missing file.
            let absolute = std::fs::canonicalize(file)
                .with_context(|| format!("--{key} {}", file.display()))?;
            sim.insert(key.into(), absolute.display().to_string().into());
        }
    }
    table.insert("sim".into(), sim.into());
    if let Some(preset) = setup.sensor {
        let mut sensor = toml::Table::new();
        sensor.insert("preset".into(), preset.into());
        table.insert("sensor".into(), sensor.into());
    }
    let mut controller = section(&mut table, "controller")?;
    controller.insert("policy".into(), setup.policy.into());
    table.insert("controller".into(), controller.into());

    let text = toml::to_string(&table).context("cannot write the flight's configuration")?;
    let path = out.join("onboard.toml");
    std::fs::write(&path, &text).with_context(|| format!("cannot write {}", path.display()))?;
    let config = OnboardConfig::load(&path)?;
    let mut bus = BusConfig::from_env();
    if std::env::var_os("AEOS_DOMAIN").is_none() {
        // Its own domain, so that a flight never meets another run's services.
        bus.domain = format!("fly{}", std::process::id());
    }
    if std::env::var_os("RUST_LOG").is_none() {
        // The services' progress is the bar; their warnings still show.
        std::env::set_var("RUST_LOG", "warn,iceoryx2=error");
    }
    let mut tick = |statuses: &StatusTable| {
        if let Some(status) = statuses.get("controller") {
            bar.set_position(status.messages_out);
        }
    };
    let outcome = run_with(&config, Some(&path), bus, Progress::Callback(&mut tick))?;
    if !outcome.clean {
        tracing::warn!("the pipeline did not shut down cleanly (shared memory left behind)");
    }
    Ok(outcome.faults)
}
