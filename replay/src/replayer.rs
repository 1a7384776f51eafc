use std::collections::{BTreeMap, HashMap};
use std::sync::mpsc;
use std::time::Duration;

use aeos_bus::{monotonic_ns, open_byte_publisher, sleep_until, Bus, BytePublisher};
use aeos_types::{MessageKind, Stage, Trace};

use crate::{FlightLog, LogError, RawRecord, TimeOrdered};

/// How fast a log is played.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// Log time divided by this factor (1.0 = as recorded).
    Factor(f64),
    /// As fast as subscribers take the messages (use lossless delivery).
    Max,
}

#[derive(Debug, Clone)]
pub struct ReplayOptions {
    pub speed: Speed,
    /// Start again at the end, shifting log times so that time keeps increasing.
    pub looped: bool,
    /// Stop after this much log time (a looped soak run); `None`: at the end.
    pub stop_after: Option<Duration>,
    /// Topics to play (all raw topics of the file when `None`).
    pub topics: Option<Vec<MessageKind>>,
    /// Wait until every played topic has this many subscribers before the first message.
    pub wait_subscribers: usize,
    pub wait_timeout: Duration,
    /// How far topics may interleave out of log-time order in the file.
    pub reorder_window: Duration,
    /// Overwrite the source stamp of each message with its publish time (for latency runs);
    /// off, the messages go out byte for byte as recorded.
    pub restamp: bool,
    /// A message published later than this after its deadline counts as late.
    pub late_after: Duration,
    /// Time the publishers stay up after the last message. A subscriber maps a publisher's
    /// shared memory when it next receives; one that wakes after the publisher is gone
    /// would miss what it had not taken yet.
    pub linger: Duration,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            speed: Speed::Factor(1.0),
            looped: false,
            stop_after: None,
            topics: None,
            wait_subscribers: 1,
            wait_timeout: Duration::from_secs(10),
            reorder_window: Duration::from_secs(1),
            restamp: false,
            late_after: Duration::from_millis(1),
            linger: Duration::from_millis(1000),
        }
    }
}

/// What a replay did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplayReport {
    pub published: u64,
    pub per_topic: BTreeMap<String, u64>,
    /// Messages left out because they were bad (out of order, oversized).
    pub skipped: u64,
    pub late: u64,
    pub max_late_us: f64,
    /// Deliveries the bus gave up because a subscriber stayed full.
    pub dropped: u64,
    /// Log time covered, and the wall time it took.
    pub log_span_s: f64,
    pub wall_s: f64,
    /// Problems met in the file, in order; a corrupt or truncated end is the last.
    pub errors: Vec<String>,
    pub interrupted: bool,
}

impl ReplayReport {
    /// How many times faster than recorded the replay ran.
    pub fn speedup(&self) -> f64 {
        if self.wall_s > 0.0 {
            self.log_span_s / self.wall_s
        } else {
            0.0
        }
    }
}

/// Time given to subscribers to connect after they were found.
const CONNECT_SETTLE: Duration = Duration::from_millis(300);

const STAMP_OFFSET: usize = core::mem::offset_of!(Trace, stamps_ns) + 8 * Stage::Source as usize;

/// How far a replay has come, reported about ten times a second.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayProgress {
    pub published: u64,
    /// Log time played, and the log time of one pass through the file.
    pub log_done_s: f64,
    pub log_total_s: f64,
}

/// Publishes the raw messages of `log` on their topics on an absolute-deadline schedule.
/// A reader thread parses and orders the file ahead of the publisher.
pub fn replay(
    bus: &Bus,
    log: &FlightLog,
    options: &ReplayOptions,
) -> Result<ReplayReport, LogError> {
    replay_with_progress(bus, log, options, &mut |_| {})
}

/// [`replay`], calling `on_progress` as it goes.
pub fn replay_with_progress(
    bus: &Bus,
    log: &FlightLog,
    options: &ReplayOptions,
    on_progress: &mut dyn FnMut(&ReplayProgress),
) -> Result<ReplayReport, LogError> {
    replay_into(bus, log, options, Vec::new(), on_progress)
}

/// [`replay_with_progress`] with some topics going to `sinks` instead of the bus (a sensor
/// emulator that sends them as the device would, for instance).
pub fn replay_into(
    bus: &Bus,
    log: &FlightLog,
    options: &ReplayOptions,
    sinks: Vec<Box<dyn BytePublisher>>,
    on_progress: &mut dyn FnMut(&ReplayProgress),
) -> Result<ReplayReport, LogError> {
    let summary = log.summary();
    let log_total_s = summary
        .topics
        .values()
        .filter(|t| options.topics.as_ref().is_none_or(|k| k.contains(&t.kind)))
        .fold(None, |span: Option<(u64, u64)>, t| {
            Some(span.map_or((t.first_ns, t.last_ns), |(a, b)| {
                (a.min(t.first_ns), b.max(t.last_ns))
            }))
        })
        .map_or(0.0, |(a, b)| (b - a) as f64 / 1e9);
    let kinds: Vec<MessageKind> = match &options.topics {
        Some(kinds) => kinds.clone(),
        None => summary.topics.values().map(|t| t.kind).collect(),
    };
    if kinds.is_empty() {
        return Err(LogError::MissingTopic {
            path: log.path().to_path_buf(),
            topic: "(any raw AEOS topic)".to_string(),
            available: "none".to_string(),
        });
    }
    let mut publishers = HashMap::<MessageKind, Box<dyn BytePublisher>>::new();
    for sink in sinks {
        publishers.insert(sink.kind(), sink);
    }
    for &kind in &kinds {
        if let std::collections::hash_map::Entry::Vacant(slot) = publishers.entry(kind) {
            slot.insert(open_byte_publisher(bus, kind)?);
        }
    }
    wait_for_subscribers(bus, &publishers, options)?;

    let window_ns = options.reorder_window.as_nanos() as u64;
    let mut report = ReplayReport::default();
    let (to_publisher, records) = mpsc::sync_channel::<Result<RawRecord, LogError>>(512);
    std::thread::scope(|scope| {
        let reader_kinds = kinds.clone();
        scope.spawn(move || {
            let mut offset_ns = 0u64;
            loop {
                let mut last_ns = None;
                let mut first_ns = None;
                let mut fatal = false;
                for item in TimeOrdered::new(log.raw_records(Some(&reader_kinds)), window_ns) {
                    let item = item.map(|mut r| {
                        first_ns.get_or_insert(r.log_time_ns);
                        last_ns = Some(r.log_time_ns);
                        r.log_time_ns += offset_ns;
                        if offset_ns > 0 {
                            shift_message_times(r.kind, &mut r.data, offset_ns);
                        }
                        r
                    });
                    fatal |= matches!(
                        item,
                        Err(LogError::Corrupt { .. } | LogError::Truncated { .. })
                    );
                    if to_publisher.send(item).is_err() {
                        return;
                    }
                }
                let (Some(first), Some(last)) = (first_ns, last_ns) else {
                    return;
                };
                if !options.looped || fatal {
                    return;
                }
                // The next pass starts one mean message interval after this one ended.
                offset_ns += last - first + 100_000_000;
            }
        });

        let mut t0: Option<(u64, u64)> = None;
        let mut last_progress_ns = 0u64;
        let mut first_log = None;
        let mut last_log = 0;
        for item in records.iter() {
            let mut record = match item {
                Ok(record) => record,
                Err(e) => {
                    tracing::warn!("{e}");
                    if matches!(
                        e,
                        LogError::OutOfOrder { .. }
                            | LogError::FarFromClock { .. }
                            | LogError::Oversized { .. }
                    ) {
                        report.skipped += 1;
                    }
                    report.errors.push(e.to_string());
                    continue;
                }
            };
            let &mut (log_start, wall_start) =
                t0.get_or_insert_with(|| (record.log_time_ns, monotonic_ns() + 5_000_000));
            first_log.get_or_insert(record.log_time_ns);
            last_log = record.log_time_ns;
            if let Speed::Factor(factor) = options.speed {
                let offset = (record.log_time_ns.saturating_sub(log_start)) as f64 / factor;
                let deadline = wall_start + offset as u64;
                sleep_until(deadline);
                let late_ns = monotonic_ns().saturating_sub(deadline);
                if late_ns > options.late_after.as_nanos() as u64 {
                    report.late += 1;
                }
                report.max_late_us = report.max_late_us.max(late_ns as f64 / 1e3);
            }
            if bus.termination_requested() {
                report.interrupted = true;
                break;
            }
            if options.stop_after.is_some_and(|limit| {
                record.log_time_ns.saturating_sub(log_start) > limit.as_nanos() as u64
            }) {
                break;
            }
            if options.restamp && record.data.len() >= STAMP_OFFSET + 8 {
                let now = monotonic_ns().to_le_bytes();
                record.data[STAMP_OFFSET..STAMP_OFFSET + 8].copy_from_slice(&now);
            }
            let Some(publisher) = publishers.get_mut(&record.kind) else {
                continue;
            };
            publisher.publish_bytes(&record.data)?;
            report.published += 1;
            *report
                .per_topic
                .entry(record.kind.topic().to_string())
                .or_insert(0) += 1;
            let now = monotonic_ns();
            if now.saturating_sub(last_progress_ns) > 100_000_000 {
                last_progress_ns = now;
                on_progress(&ReplayProgress {
                    published: report.published,
                    log_done_s: record.log_time_ns.saturating_sub(log_start) as f64 / 1e9,
                    log_total_s,
                });
            }
        }
        drop(records);
        report.dropped = publishers.values().map(|p| p.stats().dropped).sum();
        if let (Some((_, wall_start)), Some(first)) = (t0, first_log) {
            report.wall_s = monotonic_ns().saturating_sub(wall_start) as f64 / 1e9;
            report.log_span_s = last_log.saturating_sub(first) as f64 / 1e9;
        }
        Ok::<(), LogError>(())
    })?;
    if report.published > 0 && !report.interrupted {
        std::thread::sleep(options.linger);
    }
    Ok(report)
}

/// A later pass of a looped replay: the message's own times move on with the log's, so that
/// subscribers see time keep going forward (the trace's origin, and the times after the
/// trace: `time_ns`, or a scan's start and end). Times left unset (0) stay unset.
pub fn shift_message_times(kind: MessageKind, data: &mut [u8], offset_ns: u64) {
    const AFTER_TRACE: usize = core::mem::size_of::<Trace>();
    let fields: &[usize] = match kind {
        MessageKind::ServiceStatus => &[],
        MessageKind::LidarScan => &[0, AFTER_TRACE, AFTER_TRACE + 8],
        _ => &[0, AFTER_TRACE],
    };
    for &at in fields {
        if let Some(bytes) = data.get_mut(at..at + 8) {
            let mut value = [0u8; 8];
            value.copy_from_slice(bytes);
            let time = u64::from_le_bytes(value);
            if time != 0 {
                bytes.copy_from_slice(&time.saturating_add(offset_ns).to_le_bytes());
            }
        }
    }
}

fn wait_for_subscribers(
    bus: &Bus,
    publishers: &HashMap<MessageKind, Box<dyn BytePublisher>>,
    options: &ReplayOptions,
) -> Result<(), LogError> {
    if options.wait_subscribers == 0 {
        return Ok(());
    }
    let deadline = monotonic_ns() + options.wait_timeout.as_nanos() as u64;
    loop {
        let missing: Vec<String> = publishers
            .values()
            .filter(|p| p.subscriber_count() < options.wait_subscribers)
            .map(|p| {
                format!(
                    "{} ({} subscriber(s))",
                    p.kind().topic(),
                    p.subscriber_count()
                )
            })
            .collect();
        if missing.is_empty() {
            // Subscribers map a new publisher's memory on their next receive: wake them and
            // give them a moment, or the first messages at full speed would be lost.
            for publisher in publishers.values() {
                publisher.wake_subscribers();
            }
            std::thread::sleep(CONNECT_SETTLE);
            return Ok(());
        }
        if monotonic_ns() > deadline || bus.termination_requested() {
            return Err(LogError::Bus(aeos_bus::BusError::Wait {
                reason: format!(
                    "waited {:?} for {} subscriber(s) on every topic; still short: {}",
                    options.wait_timeout,
                    options.wait_subscribers,
                    missing.join(", ")
                ),
            }));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeos_types::{LidarScan, RawImu};

    #[test]
    fn a_later_pass_moves_every_time_of_a_message_but_leaves_unset_ones() {
        let mut imu: RawImu = bytemuck::Zeroable::zeroed();
        imu.trace.origin_time_ns = 5;
        imu.time_ns = 7;
        imu.accel = [1.0, 2.0, 3.0];
        let mut bytes = bytemuck::bytes_of(&imu).to_vec();
        shift_message_times(MessageKind::RawImu, &mut bytes, 1000);
        let moved: RawImu = bytemuck::pod_read_unaligned(&bytes);
        assert_eq!((moved.trace.origin_time_ns, moved.time_ns), (1005, 1007));
        assert_eq!(moved.accel, imu.accel);
        assert_eq!(moved.trace.stamps_ns, imu.trace.stamps_ns);

        let mut scan: Box<LidarScan> = bytemuck::zeroed_box();
        scan.start_time_ns = 10;
        scan.end_time_ns = 20;
        let mut bytes = bytemuck::bytes_of(&*scan)[..200].to_vec();
        shift_message_times(MessageKind::LidarScan, &mut bytes, 1000);
        let head = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap());
        let after = core::mem::size_of::<Trace>();
        assert_eq!((head(0), head(after), head(after + 8)), (0, 1010, 1020));
    }
}
