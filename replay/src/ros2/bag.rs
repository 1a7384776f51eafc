//! A ROS 2 bag opened for reading: a directory with `metadata.yaml` and its MCAP files, or
//! one MCAP file of the `ros2` profile. Files are read through, never mapped (see
//! `file_source`), one after the other in the order the metadata lists them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::parse_record;
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader};

use crate::file_source;
use crate::ros2::BagError;
use crate::FlightLog;

/// One topic of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagTopic {
    pub name: String,
    /// The ROS type, `sensor_msgs/msg/Imu`.
    pub msgtype: String,
    pub encoding: String,
    /// Messages on it, when the bag's summary or metadata says (a truncated file has none).
    pub messages: Option<u64>,
}

/// The topics as `name (type), ...`, for errors that say what a bag has.
pub fn topic_list(topics: &[BagTopic]) -> String {
    topics
        .iter()
        .map(|t| format!("{} ({})", t.name, t.msgtype))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One message as stored, borrowed from the reader; see [`Bag::for_each_message`].
#[derive(Debug, Clone, Copy)]
pub struct BagMessageRef<'a> {
    pub topic: &'a str,
    pub msgtype: &'a str,
    pub encoding: &'a str,
    pub log_time_ns: u64,
    /// Index of this message among its topic's messages in the bag.
    pub index: u64,
    pub data: &'a [u8],
}

pub struct Bag {
    path: PathBuf,
    files: Vec<FlightLog>,
}

impl Bag {
    pub fn open(path: &Path) -> Result<Self, BagError> {
        let files = if path.is_dir() {
            let metadata = path.join("metadata.yaml");
            if !metadata.is_file() {
                return Err(BagError::NoMetadata {
                    path: path.to_path_buf(),
                });
            }
            let text = std::fs::read_to_string(&metadata).map_err(|error| BagError::Io {
                path: metadata.clone(),
                error,
            })?;
            let listed = super::metadata_yaml::relative_files(&text).map_err(|reason| {
                BagError::BadMetadata {
                    path: metadata.clone(),
                    reason,
                }
            })?;
            listed.into_iter().map(|f| path.join(f)).collect()
        } else {
            vec![path.to_path_buf()]
        };
        let mut logs = Vec::new();
        for file in files {
            if file.extension().is_some_and(|e| e == "db3") {
                return Err(BagError::Sqlite { path: file });
            }
            if file.extension().is_some_and(|e| e == "zstd" || e == "lz4") {
                return Err(BagError::CompressedFile { path: file });
            }
            logs.push(FlightLog::open(&file)?);
        }
        Ok(Self {
            path: path.to_path_buf(),
            files: logs,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The topics, from each file's summary; a file without one (its writer was killed) is
    /// walked for its channels.
    pub fn topics(&self) -> Result<Vec<BagTopic>, BagError> {
        let mut topics = BTreeMap::<String, BagTopic>::new();
        for file in &self.files {
            match file.read_summary() {
                Some(summary) => {
                    let counts = summary
                        .stats
                        .as_ref()
                        .map(|s| s.channel_message_counts.clone())
                        .unwrap_or_default();
                    for channel in summary.channels.values() {
                        let entry = topics
                            .entry(channel.topic.clone())
                            .or_insert_with(|| topic_of(channel));
                        if let Some(&n) = counts.get(&channel.id) {
                            entry.messages = Some(entry.messages.unwrap_or(0) + n);
                        }
                    }
                }
                None => {
                    let mut counts = BTreeMap::new();
                    let on_channel = |name: &str, msgtype: &str, encoding: &str| {
                        topics.entry(name.to_string()).or_insert_with(|| BagTopic {
                            name: name.to_string(),
                            msgtype: msgtype.to_string(),
                            encoding: encoding.to_string(),
                            messages: None,
                        });
                    };
                    // The damage that ends a file is the walk's to report, not the list's.
                    let _ = walk_file(file, &mut counts, on_channel, |_| Ok(()))?;
                }
            }
        }
        Ok(topics.into_values().collect())
    }

    /// Calls `visit` on every message, file after file, in file order, with its bytes
    /// borrowed from the reader (no copy): the import's path. A corrupt or truncated file
    /// ends its part; the error is returned after the other files are read, and every message
    /// before the damage has been visited. An error from `visit` stops the walk.
    pub fn for_each_message(
        &self,
        mut visit: impl FnMut(BagMessageRef<'_>) -> Result<(), BagError>,
    ) -> Result<Option<BagError>, BagError> {
        let mut counts = BTreeMap::<Arc<str>, u64>::new();
        let mut ended_by = None;
        for log in &self.files {
            if let Some(e) = walk_file(log, &mut counts, |_, _, _| {}, &mut visit)? {
                ended_by.get_or_insert(e);
            }
        }
        Ok(ended_by)
    }
}

/// A channel's topic, type and encoding.
type ChannelNames = (Arc<str>, Arc<str>, Arc<str>);

/// One file's records: `on_channel` for each channel as it is met, `visit` for each message
/// (its index counted in `counts` across files). Returns the damage that ended the file.
fn walk_file(
    log: &FlightLog,
    counts: &mut BTreeMap<Arc<str>, u64>,
    mut on_channel: impl FnMut(&str, &str, &str),
    mut visit: impl FnMut(BagMessageRef<'_>) -> Result<(), BagError>,
) -> Result<Option<BagError>, BagError> {
    let mut schemas = BTreeMap::<u16, Arc<str>>::new();
    let mut channels = BTreeMap::<u16, ChannelNames>::new();
    let mut reader = LinearReader::new_with_options(log.read_options());
    let mut source = log.source();
    let mut read = 0u64;
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let got =
                    file_source::read_up_to(&mut source, reader.insert(need)).map_err(|error| {
                        BagError::Io {
                            path: log.path().to_path_buf(),
                            error,
                        }
                    })?;
                reader.notify_read(got);
                continue;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => parse_record(opcode, data),
            Err(e) => Err(e),
        };
        let record = match record {
            Ok(r) => r,
            Err(e) => return Ok(Some(stream_error(log.path(), read, e))),
        };
        match record {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name.into());
            }
            Record::Channel(c) => {
                let msgtype = schemas
                    .get(&c.schema_id)
                    .cloned()
                    .unwrap_or_else(|| "".into());
                on_channel(&c.topic, &msgtype, &c.message_encoding);
                channels.insert(c.id, (c.topic.into(), msgtype, c.message_encoding.into()));
            }
            Record::Message { header, data } => {
                read += 1;
                let Some((topic, msgtype, encoding)) = channels.get(&header.channel_id) else {
                    continue;
                };
                let count = counts.entry(topic.clone()).or_insert(0);
                let index = *count;
                *count += 1;
                visit(BagMessageRef {
                    topic,
                    msgtype,
                    encoding,
                    log_time_ns: header.log_time,
                    index,
                    data: &data,
                })?;
            }
            _ => {}
        }
    }
    Ok(None)
}

fn topic_of(channel: &mcap::Channel<'_>) -> BagTopic {
    BagTopic {
        name: channel.topic.clone(),
        msgtype: channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default(),
        encoding: channel.message_encoding.clone(),
        messages: None,
    }
}

fn stream_error(path: &Path, messages: u64, error: mcap::McapError) -> BagError {
    let path = path.to_path_buf();
    match error {
        mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc => {
            BagError::Log(crate::LogError::Truncated { path, messages })
        }
        mcap::McapError::Io(error) => BagError::Io { path, error },
        error => BagError::Log(crate::LogError::Corrupt {
            path,
            messages,
            reason: error.to_string(),
        }),
    }
}
