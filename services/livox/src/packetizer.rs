//! Scans and IMU samples as a Mid-360 sends them: 96 points per point-cloud datagram, one
//! IMU sample per IMU datagram, each stream with its own UDP counter. For driving the real
//! driver without the sensor (the simulator's `livox-udp` output, tests, benches).

use aeos_types::{LidarPacket, RawImu, RawLidarPoint};

use crate::crc::crc32;
use crate::header::{
    DataType, PacketHeader, TimestampType, CRC_START, HEADER_LEN, PROTOCOL_VERSION,
};
use crate::imu::IMU_PAYLOAD_LEN;

/// Points per point-cloud datagram of a Mid-360 (1380 bytes with 32-bit points).
pub const MID360_POINTS_PER_DATAGRAM: usize = 96;
/// `frame_cnt` counts frames of this length (the Mid-360's 10 Hz).
const FRAME_PERIOD_NS: u64 = 100_000_000;

#[derive(Debug, Clone)]
pub struct Mid360Packetizer {
    data_type: DataType,
    timestamp_type: TimestampType,
    points_per_datagram: usize,
    udp_cnt: [u16; 2],
    buffer: Vec<u8>,
}

impl Mid360Packetizer {
    /// `data_type`: [`DataType::CartesianHigh`] or [`DataType::CartesianLow`].
    pub fn new(data_type: DataType, timestamp_type: TimestampType) -> Self {
        let points_per_datagram = MID360_POINTS_PER_DATAGRAM;
        Self {
            data_type,
            timestamp_type,
            points_per_datagram,
            udp_cnt: [0; 2],
            buffer: vec![0; HEADER_LEN + points_per_datagram * DataType::CartesianHigh.item_len()],
        }
    }

    pub fn set_data_type(&mut self, data_type: DataType) {
        if data_type != DataType::Imu {
            self.data_type = data_type;
        }
    }

    pub fn data_type(&self) -> DataType {
        self.data_type
    }

    /// Splits `packet` into datagrams and hands each to `send`. Points are spaced evenly
    /// within a datagram, as the protocol assumes: a datagram's first point keeps its exact
    /// time, the others are off by the rounding of `time_interval` to 0.1 us.
    pub fn points<E>(
        &mut self,
        packet: &LidarPacket,
        mut send: impl FnMut(&[u8]) -> Result<(), E>,
    ) -> Result<(), E> {
        for chunk in packet.points().chunks(self.points_per_datagram) {
            let len = self.encode_points(packet.time_ns, chunk);
            send(&self.buffer[..len])?;
        }
        Ok(())
    }

    fn encode_points(&mut self, packet_ns: u64, chunk: &[RawLidarPoint]) -> usize {
        let (first, last) = (chunk[0].offset_ns, chunk[chunk.len() - 1].offset_ns);
        let time_interval = if chunk.len() > 1 {
            let spacing = f64::from(last.saturating_sub(first)) / (chunk.len() - 1) as f64;
            (spacing * chunk.len() as f64 / 100.0)
                .round()
                .min(f64::from(u16::MAX)) as u16
        } else {
            0
        };
        let payload = chunk.len() * self.data_type.item_len();
        crate::points::encode(
            self.data_type,
            chunk,
            &mut self.buffer[HEADER_LEN..HEADER_LEN + payload],
        );
        self.finish(
            Stream::Points,
            packet_ns + u64::from(first),
            time_interval,
            chunk.len(),
            payload,
        )
    }

    /// One IMU datagram for `sample`.
    pub fn imu<E>(
        &mut self,
        sample: &RawImu,
        send: impl FnOnce(&[u8]) -> Result<(), E>,
    ) -> Result<(), E> {
        let mut payload = [0u8; IMU_PAYLOAD_LEN];
        crate::imu::encode(sample, &mut payload);
        self.buffer[HEADER_LEN..HEADER_LEN + IMU_PAYLOAD_LEN].copy_from_slice(&payload);
        let len = self.finish(Stream::Imu, sample.time_ns, 0, 1, IMU_PAYLOAD_LEN);
        send(&self.buffer[..len])
    }

    fn finish(
        &mut self,
        stream: Stream,
        timestamp_ns: u64,
        time_interval: u16,
        count: usize,
        payload: usize,
    ) -> usize {
        let len = HEADER_LEN + payload;
        let counter = &mut self.udp_cnt[stream as usize];
        let mut header = PacketHeader {
            version: PROTOCOL_VERSION,
            length: len as u16,
            time_interval,
            dot_num: count as u16,
            udp_cnt: *counter,
            frame_cnt: (timestamp_ns / FRAME_PERIOD_NS) as u8,
            data_type: match stream {
                Stream::Imu => DataType::Imu.wire(),
                Stream::Points => self.data_type.wire(),
            },
            time_type: self.timestamp_type.wire(),
            crc32: 0,
            timestamp_ns,
        };
        *counter = counter.wrapping_add(1);
        self.buffer[CRC_START..CRC_START + 8].copy_from_slice(&timestamp_ns.to_le_bytes());
        header.crc32 = crc32(&self.buffer[CRC_START..len]);
        let mut head = [0u8; HEADER_LEN];
        header.write(&mut head);
        self.buffer[..HEADER_LEN].copy_from_slice(&head);
        len
    }
}

#[derive(Debug, Clone, Copy)]
enum Stream {
    Points = 0,
    Imu = 1,
}
