//! Ingest and LIO over a flight log in log-time order, like the pipeline would: the shared
//! loop of `aeos lio` and `aeos export-bag`.

use aeos_pipeline::{ChainError, OdometryChain, OdometryOutput};
use aeos_replay::{FlightLog, MessageBuf, TimeOrdered};
use aeos_types::{LidarPacket, MessageKind, NoClock, RawEncoder, RawImu};

/// What the loop hands its caller, in log-time order.
pub enum ChainEvent<'a> {
    /// A sensor or truth message of the log, before the chain sees it.
    Record(&'a MessageBuf),
    /// A scan the chain finished, with its estimate or why it has none.
    Scan(OdometryOutput<'a>),
}

/// Problems skipped on the way: unreadable records and messages the chain refused.
pub struct ChainRun {
    pub problems: u64,
}

/// The topics the chain reads, and the truth.
pub const CHAIN_INPUTS: [MessageKind; 4] = [
    MessageKind::LidarPacket,
    MessageKind::RawImu,
    MessageKind::RawEncoder,
    MessageKind::GroundTruth,
];

pub fn run_chain(
    log: &FlightLog,
    chain: &mut OdometryChain,
    mut on: impl FnMut(ChainEvent<'_>),
) -> ChainRun {
    let mut buf = MessageBuf::new(MessageKind::LidarPacket);
    let mut problems = 0u64;
    for record in TimeOrdered::new(log.raw_records(Some(&CHAIN_INPUTS)), 1_000_000_000) {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                tracing::warn!("{e}");
                problems += 1;
                continue;
            }
        };
        if !buf.fill(record.kind, &record.data) {
            tracing::warn!(
                "{}: a message of {} bytes, longer than its type's {}: skipped",
                record.kind.topic(),
                record.data.len(),
                record.kind.size()
            );
            problems += 1;
            continue;
        }
        on(ChainEvent::Record(&buf));
        if let Err(e) = push_record(chain, &buf, |out| on(ChainEvent::Scan(out))) {
            tracing::warn!("{}: {e}", record.kind.topic());
            problems += 1;
        }
    }
    chain.finish(&NoClock, |out| on(ChainEvent::Scan(out)));
    ChainRun { problems }
}

/// Feeds one sensor message to the chain (anything else is left alone); each scan it
/// completes goes to `on_scan`.
pub fn push_record(
    chain: &mut OdometryChain,
    buf: &MessageBuf,
    on_scan: impl FnMut(OdometryOutput<'_>),
) -> Result<(), ChainError> {
    match buf.kind() {
        MessageKind::RawImu => buf
            .view::<RawImu>()
            .map_or(Ok(()), |raw| chain.push_raw_imu(raw).map(|_| ())),
        MessageKind::RawEncoder => buf
            .view::<RawEncoder>()
            .map_or(Ok(()), |raw| chain.push_raw_encoder(raw).map(|_| ())),
        MessageKind::LidarPacket => buf.view::<LidarPacket>().map_or(Ok(()), |packet| {
            chain.push_packet(packet, &NoClock, on_scan)
        }),
        _ => Ok(()),
    }
}
