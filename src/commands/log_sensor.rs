//! Which sensor model an offline tool processes a flight log with: the one the log
//! records, unless `--sensor` overrides it; a log that records none gets the default
//! sensor and a warning that names it.

use aeos_replay::FlightLog;
use aeos_types::SensorModel;
use anyhow::Context;
use clap::Args;

/// The `[sensor]` section that flies the sensor model `log` records, for stages started as
/// processes; `None` (and a warning) when it records none.
pub fn sensor_section(log: &FlightLog) -> anyhow::Result<Option<toml::Value>> {
    let Some(model) = log.sensor_model()? else {
        tracing::warn!(
            "{} records no sensor model: the stages run with the configuration's [sensor]",
            log.path().display()
        );
        return Ok(None);
    };
    let settings = aeos_types::SensorSettings {
        preset: model.name.clone(),
        mounting: Some(model.mounting),
    };
    if settings.to_model().ok().as_ref() != Some(&model) {
        anyhow::bail!(
            "{}: its sensor {:?} is not a preset with a mounting, which is all [sensor] can \
             express yet",
            log.path().display(),
            model.name
        );
    }
    Ok(Some(toml::Value::try_from(settings)?))
}

#[derive(Debug, Clone, Args)]
pub struct SensorOverride {
    /// A sensor preset (mid360-tilted, narrow70) in place of the one the log records.
    #[arg(long = "sensor")]
    pub preset: Option<String>,
}

impl SensorOverride {
    pub fn resolve(&self, log: &FlightLog) -> anyhow::Result<SensorModel> {
        if let Some(name) = &self.preset {
            let model = SensorModel::preset(name).context("--sensor")?;
            if let Ok(Some(recorded)) = log.sensor_model() {
                if recorded != model {
                    tracing::warn!(
                        "{}: recorded with sensor {:?}; processing it as {:?} (--sensor)",
                        log.path().display(),
                        recorded.name,
                        model.name
                    );
                }
            }
            return Ok(model);
        }
        match log.sensor_model()? {
            Some(model) => {
                tracing::info!(
                    "{}: sensor {:?} (recorded)",
                    log.path().display(),
                    model.name
                );
                Ok(model)
            }
            None => {
                let model = SensorModel::mid360_tilted();
                tracing::warn!(
                    "{} records no sensor model: processing it with the default sensor {:?}; \
                     pass --sensor if it was flown with another",
                    log.path().display(),
                    model.name
                );
                Ok(model)
            }
        }
    }
}
