//! The sensor model a flight was flown with, as an MCAP metadata record: `aeos.sensor`,
//! whose key `model` holds the model as TOML. Offline tools read it back so that a log is
//! processed with the mounting it was recorded with.

use std::collections::BTreeMap;

use aeos_types::SensorModel;
use std::io::Seek;
use std::os::unix::fs::FileExt;

use mcap::records::{Metadata, MetadataIndex, Record};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
use mcap::sans_io::{LinearReadEvent, LinearReader};
use mcap::{parse_record, Summary};

use crate::{file_source, FlightLog, LogError};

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
        match self.read_summary() {
            Some(summary) => summary
                .metadata_indexes
                .iter()
                .filter(|index| index.name == name)
                .find_map(|index| self.metadata_at(index)),
            None => self.walk_for_metadata(name),
        }
    }

    pub(crate) fn read_summary(&self) -> Option<Summary> {
        let options = SummaryReaderOptions::default()
            .with_file_size(self.len())
            .with_record_length_limit(self.record_length_limit());
        let mut reader = SummaryReader::new_with_options(options);
        let mut file = self.file();
        while let Some(event) = reader.next_event() {
            match event.ok()? {
                SummaryReadEvent::ReadRequest(need) => {
                    let read = file_source::read_up_to(&mut file, reader.insert(need)).ok()?;
                    reader.notify_read(read);
                }
                SummaryReadEvent::SeekRequest(to) => reader.notify_seeked(file.seek(to).ok()?),
            }
        }
        reader.finish()
    }

    /// The metadata record an index points at.
    fn metadata_at(&self, index: &MetadataIndex) -> Option<Metadata> {
        let end = index.offset.checked_add(index.length)?;
        if end > self.len() {
            return None;
        }
        let mut record = vec![0; usize::try_from(index.length).ok()?];
        self.file().read_exact_at(&mut record, index.offset).ok()?;
        let in_record = MetadataIndex {
            offset: 0,
            ..index.clone()
        };
        mcap::read::metadata(&record, &in_record).ok()
    }

    /// Walks the records from the start without opening the chunks (the recorder writes the
    /// metadata right after the header).
    fn walk_for_metadata(&self, name: &str) -> Option<Metadata> {
        let mut reader = LinearReader::new_with_options(self.read_options().with_emit_chunks(true));
        let mut source = self.source();
        while let Some(event) = reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let read = file_source::read_up_to(&mut source, reader.insert(need)).ok()?;
                    reader.notify_read(read);
                }
                Ok(LinearReadEvent::Record { data, opcode }) => match parse_record(opcode, data) {
                    Ok(Record::Metadata(m)) if m.name == name => return Some(m),
                    Ok(_) => {}
                    Err(_) => return None,
                },
                Err(_) => return None,
            }
        }
        None
    }
}
