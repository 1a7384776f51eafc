//! Datagrams from the sensor's point-cloud and IMU ports into `sensor/lidar` packets and
//! `sensor/imu` samples. A datagram is checked in full before anything is written out, so a
//! bad one is skipped whole and never reaches a scan.

use aeos_types::{LidarPacket, RawImu, PACKET_MAX_POINTS};

use crate::crc::crc32;
use crate::faults::{FaultCounters, PacketFault};
use crate::header::{
    DataType, PacketHeader, TimestampType, CRC_START, HEADER_LEN, PROTOCOL_VERSION,
};
use crate::imu::IMU_PAYLOAD_LEN;

/// How far behind the expected UDP counter a datagram may be and still count as a duplicate
/// or a reordered one (skipped); farther back, the sensor has started counting over.
pub const REORDER_WINDOW: u16 = 64;

/// The two streams of a Mid-360, each with its own port and UDP counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    Points,
    Imu,
}

impl Stream {
    pub fn name(self) -> &'static str {
        match self {
            Stream::Points => "point-cloud",
            Stream::Imu => "IMU",
        }
    }
}

/// Whether a datagram went into the packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Append {
    Added(Decoded),
    /// It does not fit this packet; nothing was consumed.
    Full,
}

/// An empty packet always has room for one datagram: `check` bounds `dot_num` by the
/// packet's capacity and a lone datagram's span by 65535 x 100 ns.
fn unreachable_full() -> Result<Decoded, PacketFault> {
    Err(PacketFault::TooManyPoints {
        dot_num: u16::MAX,
        max: PACKET_MAX_POINTS,
    })
}

/// What a good datagram held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decoded {
    pub timestamp_ns: u64,
    pub timestamp_type: TimestampType,
    /// Points written (0 for IMU).
    pub points: usize,
    pub udp_cnt: u16,
}

/// Checks and decodes datagrams, keeping the UDP counters, the fault counts and the
/// timestamp type.
#[derive(Debug, Clone)]
pub struct Mid360Decoder {
    check_crc: bool,
    sensor_id: u32,
    next_counter: [Option<u16>; 2],
    timestamp_type: Option<TimestampType>,
    counters: FaultCounters,
    decoded: [u64; 2],
}

impl Mid360Decoder {
    /// `check_crc`: skip datagrams whose CRC-32 (over timestamp and payload) disagrees.
    pub fn new(check_crc: bool, sensor_id: u32) -> Self {
        Self {
            check_crc,
            sensor_id,
            next_counter: [None; 2],
            timestamp_type: None,
            counters: FaultCounters::default(),
            decoded: [0; 2],
        }
    }

    pub fn counters(&self) -> &FaultCounters {
        &self.counters
    }

    /// Datagrams decoded, point-cloud and IMU.
    pub fn decoded(&self) -> [u64; 2] {
        self.decoded
    }

    /// The timestamp type of the last good datagram.
    pub fn timestamp_type(&self) -> Option<TimestampType> {
        self.timestamp_type
    }

    /// A point-cloud datagram into `out` alone (`time_ns`, `sensor_id`, `len`, `points`;
    /// the trace is the caller's). On a fault `out` is untouched.
    pub fn decode_points(
        &mut self,
        datagram: &[u8],
        out: &mut LidarPacket,
    ) -> Result<Decoded, PacketFault> {
        let len = out.len;
        out.len = 0;
        match self.append_points(datagram, out) {
            Ok(Append::Added(decoded)) => Ok(decoded),
            Ok(Append::Full) => unreachable_full(),
            Err(fault) => {
                out.len = len;
                Err(fault)
            }
        }
    }

    /// A point-cloud datagram appended to the points already in `out` (several datagrams
    /// that arrive together go out as one packet). [`Append::Full`] when it does not fit
    /// (no room, or its time is before the packet's): nothing is consumed, send `out` and
    /// append again to an empty one. On a fault `out` is untouched.
    pub fn append_points(
        &mut self,
        datagram: &[u8],
        out: &mut LidarPacket,
    ) -> Result<Append, PacketFault> {
        let (header, data_type) = match self.check(datagram, Stream::Points) {
            Ok(checked) => checked,
            Err(fault) => {
                self.counters.record(Stream::Points.name(), &fault);
                return Err(fault);
            }
        };
        let count = usize::from(header.dot_num);
        let start = (out.len as usize).min(PACKET_MAX_POINTS);
        let base_ns = if start == 0 {
            0
        } else {
            match header.timestamp_ns.checked_sub(out.time_ns) {
                Some(base) => base,
                None => return Ok(Append::Full),
            }
        };
        let span_ns = base_ns + header.point_interval_ns() * u64::from(header.dot_num);
        if start + count > PACKET_MAX_POINTS || span_ns > u64::from(u32::MAX) {
            return Ok(Append::Full);
        }
        if let Err(fault) = self.advance_counter(Stream::Points, header.udp_cnt) {
            self.counters.record(Stream::Points.name(), &fault);
            return Err(fault);
        }
        crate::points::decode(
            data_type,
            &datagram[HEADER_LEN..],
            base_ns,
            header.point_interval_ns(),
            &mut out.points[start..start + count],
        );
        if start == 0 {
            out.time_ns = header.timestamp_ns;
            out.sensor_id = self.sensor_id;
        }
        out.len = (start + count) as u32;
        Ok(Append::Added(self.accepted(Stream::Points, &header, count)))
    }

    /// An IMU datagram into `out` (in g and rad/s, as sent). On a fault `out` is untouched.
    pub fn decode_imu(
        &mut self,
        datagram: &[u8],
        out: &mut RawImu,
    ) -> Result<Decoded, PacketFault> {
        let result = self.check(datagram, Stream::Imu);
        let (header, _) = self.counted(Stream::Imu, result)?;
        let mut payload = [0u8; IMU_PAYLOAD_LEN];
        payload.copy_from_slice(&datagram[HEADER_LEN..HEADER_LEN + IMU_PAYLOAD_LEN]);
        crate::imu::decode(&payload, header.timestamp_ns, out);
        Ok(self.accepted(Stream::Imu, &header, 0))
    }

    fn counted(
        &mut self,
        stream: Stream,
        result: Result<(PacketHeader, DataType), PacketFault>,
    ) -> Result<(PacketHeader, DataType), PacketFault> {
        let checked = result.and_then(|(header, data_type)| {
            self.advance_counter(stream, header.udp_cnt)?;
            Ok((header, data_type))
        });
        if let Err(fault) = &checked {
            self.counters.record(stream.name(), fault);
        }
        checked
    }

    fn accepted(&mut self, stream: Stream, header: &PacketHeader, points: usize) -> Decoded {
        self.decoded[stream as usize] += 1;
        let timestamp_type = TimestampType::from_wire(header.time_type);
        if self.timestamp_type != Some(timestamp_type) {
            tracing::info!(
                "livox: timestamps are {} (time_type {})",
                timestamp_type.name(),
                header.time_type
            );
            self.timestamp_type = Some(timestamp_type);
        }
        Decoded {
            timestamp_ns: header.timestamp_ns,
            timestamp_type,
            points,
            udp_cnt: header.udp_cnt,
        }
    }

    /// Everything but the counter, in the order that names the first thing wrong.
    fn check(
        &self,
        datagram: &[u8],
        stream: Stream,
    ) -> Result<(PacketHeader, DataType), PacketFault> {
        let header = PacketHeader::parse(datagram)?;
        if header.version != PROTOCOL_VERSION {
            return Err(PacketFault::WrongVersion {
                version: header.version,
            });
        }
        if usize::from(header.length) != datagram.len() {
            return Err(PacketFault::LengthMismatch {
                declared: header.length,
                received: datagram.len(),
            });
        }
        let data_type =
            DataType::from_wire(header.data_type).ok_or(PacketFault::UnknownDataType {
                data_type: header.data_type,
            })?;
        if (data_type == DataType::Imu) != (stream == Stream::Imu) {
            return Err(PacketFault::WrongStream {
                data_type: header.data_type,
                stream: stream.name(),
            });
        }
        let payload = datagram.len() - HEADER_LEN;
        let expected = usize::from(header.dot_num) * data_type.item_len();
        let count_ok = match data_type {
            DataType::Imu => header.dot_num == 1,
            _ => header.dot_num > 0,
        };
        if !count_ok || payload != expected {
            return Err(PacketFault::PointCountMismatch {
                dot_num: header.dot_num,
                data_type: header.data_type,
                expected,
                payload,
            });
        }
        if usize::from(header.dot_num) > PACKET_MAX_POINTS {
            return Err(PacketFault::TooManyPoints {
                dot_num: header.dot_num,
                max: PACKET_MAX_POINTS,
            });
        }
        if self.check_crc {
            let computed = crc32(&datagram[CRC_START..]);
            if computed != header.crc32 {
                return Err(PacketFault::CrcMismatch {
                    carried: header.crc32,
                    computed,
                });
            }
        }
        Ok((header, data_type))
    }

    /// A counter ahead of the expected one means lost packets (counted; the datagram is
    /// good and kept). A little behind: a duplicate or a reordered datagram, skipped, since
    /// its points would go back in time. Far behind: the sensor counts from the start again.
    fn advance_counter(&mut self, stream: Stream, got: u16) -> Result<(), PacketFault> {
        let slot = &mut self.next_counter[stream as usize];
        if let Some(expected) = *slot {
            let ahead = got.wrapping_sub(expected);
            let behind = expected.wrapping_sub(got);
            if ahead != 0 && ahead < 0x8000 {
                self.counters
                    .record_gap(stream.name(), expected, got, u64::from(ahead));
            } else if behind != 0 && behind <= REORDER_WINDOW {
                return Err(PacketFault::CounterBackwards {
                    previous: expected.wrapping_sub(1),
                    got,
                });
            } else if behind != 0 {
                self.counters
                    .record_restart(stream.name(), expected.wrapping_sub(1), got);
            }
        }
        *slot = Some(got.wrapping_add(1));
        Ok(())
    }
}
