use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use aeos_types::MessageKind;
use mcap::records::MessageHeader;

use crate::format::{raw_schema, PROFILE, RAW_MESSAGE_ENCODING, RAW_SCHEMA_ENCODING};
use crate::foxglove_view::views_of;
use crate::message_buf::MessageBuf;
use crate::sensor_metadata::sensor_metadata;
use crate::LogError;

/// How a flight log is written.
#[derive(Debug, Clone, PartialEq)]
pub struct WriterOptions {
    /// Bytes of messages per chunk before it is written out (default 4 MiB).
    pub chunk_size: u64,
    /// Also write Foxglove viewing channels (default true).
    pub foxglove_views: bool,
    /// The sensor model the flight is flown with, recorded as the log's `aeos.sensor`
    /// metadata (default none: offline tools then warn and assume the default sensor).
    pub sensor: Option<aeos_types::SensorModel>,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            chunk_size: 4 << 20,
            foxglove_views: true,
            sensor: None,
        }
    }
}

/// Writes AEOS messages into an MCAP file: raw channels and Foxglove views.
pub struct FlightWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    options: WriterOptions,
    raw_channels: HashMap<MessageKind, u16>,
    view_channels: HashMap<String, u16>,
    sequences: HashMap<u16, u32>,
    messages: u64,
}

impl FlightWriter {
    pub fn create(path: &Path, options: WriterOptions) -> Result<Self, LogError> {
        let file = File::create(path).map_err(|error| LogError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        let mut writer = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("aeos-replay ", env!("CARGO_PKG_VERSION")))
            .compression(None)
            .chunk_size(Some(options.chunk_size))
            .create(BufWriter::new(file))
            .map_err(|e| write_error(path, e))?;
        if let Some(model) = &options.sensor {
            let metadata = sensor_metadata(model).map_err(|reason| LogError::Write {
                path: path.to_path_buf(),
                reason,
            })?;
            writer
                .write_metadata(&metadata)
                .map_err(|e| write_error(path, e))?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            options,
            raw_channels: HashMap::new(),
            view_channels: HashMap::new(),
            sequences: HashMap::new(),
            messages: 0,
        })
    }

    /// Logs one message on its raw channel, cut after its used length, and its views.
    pub fn write(&mut self, message: &MessageBuf, publish_time_ns: u64) -> Result<(), LogError> {
        let kind = message.kind();
        let log_time = message.time_ns();
        let channel = self.raw_channel(kind)?;
        let used = message.used_len();
        self.write_on(channel, log_time, publish_time_ns, &message.bytes()[..used])?;
        if self.options.foxglove_views {
            for view in views_of(message) {
                let channel = self.view_channel(&view)?;
                self.write_on(channel, log_time, publish_time_ns, &view.data)?;
            }
        }
        self.messages += 1;
        Ok(())
    }

    /// Ends the current chunk so that everything so far survives a kill.
    pub fn flush(&mut self) -> Result<(), LogError> {
        let path = self.path.clone();
        self.writer.flush().map_err(|e| write_error(&path, e))
    }

    /// Writes the summary and closes the file; returns the number of raw messages.
    pub fn finish(mut self) -> Result<u64, LogError> {
        let path = self.path.clone();
        self.writer.finish().map_err(|e| write_error(&path, e))?;
        Ok(self.messages)
    }

    /// Raw messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    fn write_on(
        &mut self,
        channel_id: u16,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), LogError> {
        let sequence = self.sequences.entry(channel_id).or_insert(0);
        *sequence = sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time,
            publish_time,
        };
        let path = self.path.clone();
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| write_error(&path, e))
    }

    fn raw_channel(&mut self, kind: MessageKind) -> Result<u16, LogError> {
        if let Some(&id) = self.raw_channels.get(&kind) {
            return Ok(id);
        }
        let path = self.path.clone();
        let schema = self
            .writer
            .add_schema(
                kind.type_name(),
                RAW_SCHEMA_ENCODING,
                raw_schema(kind).as_bytes(),
            )
            .map_err(|e| write_error(&path, e))?;
        let id = self
            .writer
            .add_channel(schema, kind.topic(), RAW_MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|e| write_error(&path, e))?;
        self.raw_channels.insert(kind, id);
        Ok(id)
    }

    fn view_channel(&mut self, view: &crate::foxglove_view::View) -> Result<u16, LogError> {
        if let Some(&id) = self.view_channels.get(&view.topic) {
            return Ok(id);
        }
        let path = self.path.clone();
        let schema = self
            .writer
            .add_schema(&view.schema.name, &view.schema.encoding, &view.schema.data)
            .map_err(|e| write_error(&path, e))?;
        let id = self
            .writer
            .add_channel(schema, &view.topic, &view.encoding, &BTreeMap::new())
            .map_err(|e| write_error(&path, e))?;
        self.view_channels.insert(view.topic.clone(), id);
        Ok(id)
    }
}

fn write_error(path: &Path, e: mcap::McapError) -> LogError {
    LogError::Write {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}
