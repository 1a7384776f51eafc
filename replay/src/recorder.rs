use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use aeos_bus::{monotonic_ns, open_byte_subscriber, Bus, ServiceCounters, StatusReporter, Wake};
use aeos_types::MessageKind;

use crate::{FlightWriter, LogError, MessageBuf, WriterOptions};

/// What to record and how.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    pub out: PathBuf,
    pub topics: Vec<MessageKind>,
    pub writer: WriterOptions,
    /// Chunks are closed at least this often, so a killed recorder loses at most this much.
    pub flush_every: Duration,
    /// Name in `aeos/status`.
    pub service_name: String,
    /// Start a new file this often (`flight.mcap`, then `flight-2.mcap`, ...): an MCAP
    /// writer keeps one index entry per chunk for the file's summary, so one endless file
    /// grows the recorder's memory with the flight. `None`: one file.
    pub split_every: Option<Duration>,
}

/// Buffers kept for reuse between the bus side and the writer; more in flight at once are
/// freed when they come back, so a backlog does not leave the recorder holding it.
const POOL_BUFFERS: usize = 32;

/// What a recording holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordReport {
    pub messages: u64,
    pub per_topic: BTreeMap<String, u64>,
    /// Messages missing in the topics' sequence numbers while recording.
    pub sequence_gaps: u64,
}

/// Subscribes to the topics and logs every message until SIGINT/SIGTERM.
///
/// The bus side only copies each message's used bytes into a pooled buffer and hands it to
/// a writer thread, which encodes and writes MCAP and closes a chunk every `flush_every`.
pub fn record(bus: &Bus, options: &RecordOptions) -> Result<RecordReport, LogError> {
    let subscribers = options
        .topics
        .iter()
        .map(|&kind| open_byte_subscriber(bus, kind))
        .collect::<Result<Vec<_>, _>>()?;
    let waiter = bus.waiter()?;
    let _attachments = subscribers
        .iter()
        .map(|s| s.attach(&waiter))
        .collect::<Result<Vec<_>, _>>()?;
    let mut status = StatusReporter::new(bus, &options.service_name, Duration::from_secs(1))?;
    let writer = FlightWriter::create(&options.out, options.writer.clone())?;
    tracing::info!(
        "recording {} to {}",
        options
            .topics
            .iter()
            .map(|k| k.topic())
            .collect::<Vec<_>>()
            .join(", "),
        options.out.display()
    );

    let (to_writer, from_recorder) = mpsc::sync_channel::<(MessageBuf, u64)>(256);
    let (to_pool, pool) = mpsc::sync_channel::<MessageBuf>(POOL_BUFFERS);
    let files = Files {
        first: options.out.clone(),
        writer_options: options.writer.clone(),
        flush_every: options.flush_every,
        split_every: options.split_every,
    };
    let writer_thread = std::thread::Builder::new()
        .name("mcap-writer".to_string())
        .spawn(move || write_loop(writer, from_recorder, to_pool, files))
        .map_err(|error| LogError::Io {
            path: options.out.clone(),
            error,
        })?;

    let mut report = RecordReport::default();
    let mut writer_gone = false;
    let mut stopping = false;
    while !writer_gone {
        match waiter.wait(Duration::from_millis(200))? {
            Wake::Stop => stopping = true,
            Wake::Events | Wake::Timeout => {}
        }
        for subscriber in &subscribers {
            let mut on_message = |bytes: &[u8]| {
                let kind = subscriber.kind();
                let used = kind.used_len_of(bytes).unwrap_or(bytes.len());
                let mut buf = pool.try_recv().unwrap_or_else(|_| MessageBuf::new(kind));
                buf.fill(kind, &bytes[..used]);
                if to_writer.send((buf, monotonic_ns())).is_err() {
                    writer_gone = true;
                    return;
                }
                report.messages += 1;
                *report
                    .per_topic
                    .entry(kind.topic().to_string())
                    .or_insert(0) += 1;
            };
            subscriber.drain_bytes(&mut on_message)?;
        }
        report.sequence_gaps = subscribers.iter().map(|s| s.stats().gaps).sum();
        status.maybe_report(&ServiceCounters {
            messages_in: report.messages,
            messages_out: report.messages,
            sequence_gaps: report.sequence_gaps,
            ..ServiceCounters::default()
        });
        if stopping {
            break;
        }
    }
    drop(to_writer);
    let written = writer_thread.join().unwrap_or_else(|_| {
        Err(LogError::Write {
            path: options.out.clone(),
            reason: "the writer thread panicked".to_string(),
        })
    })?;
    status.report(&ServiceCounters {
        messages_in: report.messages,
        messages_out: written,
        sequence_gaps: report.sequence_gaps,
        ..ServiceCounters::default()
    });
    tracing::info!(
        "recorded {written} messages to {} ({} sequence gap(s))",
        options.out.display(),
        report.sequence_gaps
    );
    Ok(report)
}

struct Files {
    first: PathBuf,
    writer_options: WriterOptions,
    flush_every: Duration,
    split_every: Option<Duration>,
}

impl Files {
    /// `flight.mcap` for part 1, `flight-N.mcap` for part N.
    fn part(&self, n: u32) -> PathBuf {
        let stem = self
            .first
            .file_stem()
            .map_or("flight".into(), |s| s.to_string_lossy().into_owned());
        let extension = self
            .first
            .extension()
            .map_or("mcap".into(), |e| e.to_string_lossy().into_owned());
        self.first.with_file_name(format!("{stem}-{n}.{extension}"))
    }
}

fn write_loop(
    mut writer: FlightWriter,
    messages: mpsc::Receiver<(MessageBuf, u64)>,
    pool: mpsc::SyncSender<MessageBuf>,
    files: Files,
) -> Result<u64, LogError> {
    let mut last_flush = Instant::now();
    let mut file_started = Instant::now();
    let (mut part, mut written_before) = (1u32, 0u64);
    loop {
        match messages.recv_timeout(files.flush_every) {
            Ok((buf, received_ns)) => {
                writer.write(&buf, received_ns)?;
                // A full pool frees the buffer.
                let _ = pool.try_send(buf);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if last_flush.elapsed() >= files.flush_every {
            writer.flush()?;
            last_flush = Instant::now();
        }
        if files
            .split_every
            .is_some_and(|every| file_started.elapsed() >= every)
        {
            part += 1;
            let next = FlightWriter::create(&files.part(part), files.writer_options.clone())?;
            written_before += std::mem::replace(&mut writer, next).finish()?;
            tracing::info!("recording on in {}", files.part(part).display());
            file_started = Instant::now();
        }
    }
    Ok(written_before + writer.finish()?)
}
