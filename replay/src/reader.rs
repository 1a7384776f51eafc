use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};

use aeos_types::{MessageKind, ALL_TOPICS};
use mcap::read::Options;

use crate::format::{schema_size, RAW_MESSAGE_ENCODING};
use crate::LogError;

/// One raw message read back from a log: its bytes as stored (cut after the used length).
#[derive(Debug, Clone, PartialEq)]
pub struct RawRecord {
    pub kind: MessageKind,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    /// Index of this message among its topic's messages in the file.
    pub index: u64,
    pub data: Vec<u8>,
}

/// A flight log opened for reading (memory-mapped).
pub struct FlightLog {
    path: PathBuf,
    map: memmap2::Mmap,
}

/// Messages per raw topic, and what ended the read.
#[derive(Debug, Clone, PartialEq)]
pub struct LogSummary {
    pub topics: BTreeMap<String, TopicSummary>,
    /// Problems met: out-of-order messages, and a corrupt or truncated end.
    pub errors: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSummary {
    pub kind: MessageKind,
    pub messages: u64,
    pub first_ns: u64,
    pub last_ns: u64,
}

impl FlightLog {
    pub fn open(path: &Path) -> Result<Self, LogError> {
        let io = |error| LogError::Io {
            path: path.to_path_buf(),
            error,
        };
        let file = File::open(path).map_err(io)?;
        // SAFETY: the map is read-only; a log is not modified while it is replayed (a file
        // still being recorded only grows, and we read what was there when mapped).
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io)?;
        if map.len() < mcap::MAGIC.len() || &map[..mcap::MAGIC.len()] != mcap::MAGIC {
            return Err(LogError::NotMcap {
                path: path.to_path_buf(),
                reason: if map.is_empty() {
                    "the file is empty".to_string()
                } else {
                    "it does not start with the MCAP magic bytes".to_string()
                },
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            map,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file's bytes as mapped.
    pub fn bytes(&self) -> &[u8] {
        &self.map
    }

    /// The raw messages in file order, of the given kinds (all when `None`). Each topic's log
    /// times must not go backwards: a message that does is reported as
    /// [`LogError::OutOfOrder`] and the iteration goes on. A corrupt or truncated file ends
    /// the iteration with [`LogError::Corrupt`] or [`LogError::Truncated`] after every
    /// message before the damage.
    pub fn raw_records(&self, kinds: Option<&[MessageKind]>) -> RawRecords<'_> {
        let stream = mcap::MessageStream::new_with_options(
            &self.map,
            Options::IgnoreEndMagic | Options::ValidateChunkCrcs,
        );
        RawRecords {
            path: &self.path,
            stream,
            kinds: kinds.map(|k| k.to_vec()),
            channels: HashMap::new(),
            last_time: HashMap::new(),
            counts: HashMap::new(),
            messages: 0,
            done: false,
        }
    }

    /// Reads the whole file once: messages per raw topic and the problems met.
    pub fn summary(&self) -> LogSummary {
        let mut topics = BTreeMap::<String, TopicSummary>::new();
        let mut errors = Vec::new();
        for record in self.raw_records(None) {
            match record {
                Ok(r) => {
                    let t = topics
                        .entry(r.kind.topic().to_string())
                        .or_insert(TopicSummary {
                            kind: r.kind,
                            messages: 0,
                            first_ns: r.log_time_ns,
                            last_ns: r.log_time_ns,
                        });
                    t.messages += 1;
                    t.first_ns = t.first_ns.min(r.log_time_ns);
                    t.last_ns = t.last_ns.max(r.log_time_ns);
                }
                Err(e) => errors.push(e.to_string()),
            }
        }
        LogSummary { topics, errors }
    }

    /// Resolves topic names against this file: an unknown name and a topic the file does not
    /// have are both errors that say what is known or present.
    pub fn resolve_topics(&self, names: &[String]) -> Result<Vec<MessageKind>, LogError> {
        let summary = self.summary();
        let mut kinds = Vec::new();
        for name in names {
            let kind = MessageKind::from_topic(name).ok_or_else(|| LogError::UnknownTopic {
                topic: name.clone(),
                known: ALL_TOPICS.map(|k| k.topic()).join(", "),
            })?;
            if !summary.topics.contains_key(name) {
                return Err(LogError::MissingTopic {
                    path: self.path.clone(),
                    topic: name.clone(),
                    available: summary
                        .topics
                        .keys()
                        .cloned()
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
            kinds.push(kind);
        }
        Ok(kinds)
    }
}

/// Iterator over the raw messages of a [`FlightLog`]; see [`FlightLog::raw_records`].
pub struct RawRecords<'a> {
    path: &'a Path,
    stream: mcap::McapResult<mcap::MessageStream<'a>>,
    kinds: Option<Vec<MessageKind>>,
    /// Per channel id: its kind, or None for channels that are not raw AEOS channels.
    channels: HashMap<u16, Option<MessageKind>>,
    last_time: HashMap<MessageKind, u64>,
    counts: HashMap<MessageKind, u64>,
    messages: u64,
    done: bool,
}

impl RawRecords<'_> {
    fn channel_kind(
        &mut self,
        channel: &mcap::Channel<'_>,
    ) -> Result<Option<MessageKind>, LogError> {
        if let Some(&kind) = self.channels.get(&channel.id) {
            return Ok(kind);
        }
        let kind = if channel.message_encoding != RAW_MESSAGE_ENCODING {
            None
        } else {
            let schema = channel.schema.as_ref();
            let schema_name = schema.map(|s| s.name.clone()).unwrap_or_default();
            match MessageKind::from_type_name(&schema_name) {
                None => {
                    tracing::warn!(
                        "{}: channel {:?} has unknown raw type {schema_name:?}; skipped",
                        self.path.display(),
                        channel.topic
                    );
                    None
                }
                Some(kind) => {
                    let size = schema.and_then(|s| schema_size(&s.data)).unwrap_or(0);
                    if size != kind.size() {
                        return Err(LogError::LayoutMismatch {
                            path: self.path.to_path_buf(),
                            topic: channel.topic.clone(),
                            schema: schema_name,
                            expected: kind.size(),
                            got: size,
                        });
                    }
                    Some(kind)
                }
            }
        };
        self.channels.insert(channel.id, kind);
        Ok(kind)
    }

    fn stream_error(&self, error: &mcap::McapError) -> LogError {
        stream_error(self.path, self.messages, error)
    }
}

fn stream_error(path: &Path, messages: u64, error: &mcap::McapError) -> LogError {
    {
        if matches!(
            error,
            mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc
        ) {
            LogError::Truncated {
                path: path.to_path_buf(),
                messages,
            }
        } else {
            LogError::Corrupt {
                path: path.to_path_buf(),
                messages,
                reason: error.to_string(),
            }
        }
    }
}

impl Iterator for RawRecords<'_> {
    type Item = Result<RawRecord, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        loop {
            let next = match &mut self.stream {
                Ok(stream) => stream.next(),
                Err(e) => {
                    self.done = true;
                    return Some(Err(stream_error(self.path, self.messages, e)));
                }
            };
            let message = match next {
                None => {
                    self.done = true;
                    return None;
                }
                Some(Err(e)) => {
                    self.done = true;
                    return Some(Err(self.stream_error(&e)));
                }
                Some(Ok(m)) => m,
            };
            let kind = match self.channel_kind(&message.channel) {
                Ok(Some(kind)) => kind,
                Ok(None) => continue,
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            };
            self.messages += 1;
            if self.kinds.as_ref().is_some_and(|k| !k.contains(&kind)) {
                continue;
            }
            let index = *self.counts.entry(kind).and_modify(|c| *c += 1).or_insert(0);
            if message.data.len() > kind.size() {
                return Some(Err(LogError::Oversized {
                    path: self.path.to_path_buf(),
                    topic: kind.topic().to_string(),
                    index,
                    got: message.data.len(),
                    max: kind.size(),
                }));
            }
            let previous = self.last_time.get(&kind).copied();
            if let Some(previous_ns) = previous.filter(|&p| message.log_time < p) {
                return Some(Err(LogError::OutOfOrder {
                    path: self.path.to_path_buf(),
                    topic: kind.topic().to_string(),
                    index,
                    previous_ns,
                    got_ns: message.log_time,
                }));
            }
            self.last_time.insert(kind, message.log_time);
            return Some(Ok(RawRecord {
                kind,
                log_time_ns: message.log_time,
                publish_time_ns: message.publish_time,
                index,
                data: message.data.into_owned(),
            }));
        }
    }
}
