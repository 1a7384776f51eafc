//! The sensor model a flight was flown with, as an MCAP metadata record: `aeos.sensor`,
//! whose key `model` holds the model as TOML. Offline tools read it back so that a log is
//! processed with the mounting it was recorded with.

use std::collections::BTreeMap;

use aeos_types::SensorModel;
use mcap::records::{Metadata, Record};

use crate::{FlightLog, LogError};

/// The metadata record's name.
pub const SENSOR_METADATA: &str = "aeos.sensor";
/// The key under which the model's TOML is stored.
pub const SENSOR_MODEL_KEY: &str = "model";

pub(crate) fn sensor_metadata(model: &SensorModel) -> Result<Metadata, String> {
    let text = toml::to_string(model).map_err(|e| e.to_string())?;
    Ok(Metadata {
        name: SENSOR_METADATA.to_string(),
        metadata: BTreeMap::from([(SENSOR_MODEL_KEY.to_string(), text)]),
    })
}

impl FlightLog {
    /// The sensor model recorded in the log, `None` if it records none (a log from before
    /// the record existed, or from another tool). A record that does not parse is an error.
    pub fn sensor_model(&self) -> Result<Option<SensorModel>, LogError> {
        let bad = |reason: String| LogError::BadMetadata {
            path: self.path().to_path_buf(),
            name: SENSOR_METADATA,
            reason,
        };
        let Some(metadata) = self.find_metadata(SENSOR_METADATA) else {
            return Ok(None);
        };
        let text = metadata
            .metadata
            .get(SENSOR_MODEL_KEY)
            .ok_or_else(|| bad(format!("it has no key {SENSOR_MODEL_KEY:?}")))?;
        let model: SensorModel = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        model.validate().map_err(|e| bad(e.to_string()))?;
        Ok(Some(model))
    }

    /// The first metadata record of this name: from the summary's index when the file has
    /// one, else by walking the records (a log whose writer was killed has no summary).
    fn find_metadata(&self, name: &str) -> Option<Metadata> {
        let bytes = self.bytes();
        if let Ok(Some(summary)) = mcap::Summary::read(bytes) {
            return summary
                .metadata_indexes
                .iter()
                .filter(|index| index.name == name)
                .find_map(|index| mcap::read::metadata(bytes, index).ok());
        }
        let records = mcap::read::LinearReader::new_with_options(
            bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .ok()?;
        for record in records {
            match record {
                Ok(Record::Metadata(m)) if m.name == name => return Some(m),
                Ok(_) => {}
                Err(_) => return None,
            }
        }
        None
    }
}
