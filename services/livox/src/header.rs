//! The header of a point-cloud or IMU datagram (`LivoxLidarEthernetPacket`, packed, little
//! endian): 36 bytes, then the payload.
//!
//! | offset | field | type |
//! |---:|---|---|
//! | 0 | version | u8 (0) |
//! | 1 | length (header and payload) | u16 |
//! | 3 | time_interval (first to last point, 0.1 us) | u16 |
//! | 5 | dot_num | u16 |
//! | 7 | udp_cnt | u16 |
//! | 9 | frame_cnt | u8 |
//! | 10 | data_type | u8 |
//! | 11 | time_type | u8 |
//! | 12 | reserved | 12 bytes |
//! | 24 | crc32 (of timestamp and payload) | u32 |
//! | 28 | timestamp (ns) | u64 |

use crate::faults::PacketFault;

pub const HEADER_LEN: usize = 36;
/// The only version of the data protocol the Mid-360 speaks.
pub const PROTOCOL_VERSION: u8 = 0;
/// Where the CRC-32 starts: it covers the timestamp and the payload.
pub const CRC_START: usize = 28;

/// What a datagram's payload holds (`LivoxLidarPointDataType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DataType {
    /// One IMU sample: gyro x, y, z (rad/s), then acceleration x, y, z (g), six f32.
    Imu,
    /// Points as i32 millimetres x, y, z, then reflectivity u8 and tag u8 (14 bytes).
    CartesianHigh,
    /// Points as i16 centimetres x, y, z, then reflectivity u8 and tag u8 (8 bytes).
    CartesianLow,
}

impl DataType {
    pub fn from_wire(value: u8) -> Option<Self> {
        match value {
            0 => Some(Self::Imu),
            1 => Some(Self::CartesianHigh),
            2 => Some(Self::CartesianLow),
            _ => None,
        }
    }

    pub fn wire(self) -> u8 {
        match self {
            Self::Imu => 0,
            Self::CartesianHigh => 1,
            Self::CartesianLow => 2,
        }
    }

    /// Bytes of one point (or of the one IMU sample).
    pub fn item_len(self) -> usize {
        match self {
            Self::Imu => 24,
            Self::CartesianHigh => 14,
            Self::CartesianLow => 8,
        }
    }
}

/// Which clock the timestamps come from (`time_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimestampType {
    /// No synchronisation: time since the sensor powered up.
    NoSync,
    /// IEEE 1588 PTP or gPTP.
    Ptp,
    /// GPS: PPS and GPRMC.
    Gps,
    Unknown(u8),
}

impl TimestampType {
    pub fn from_wire(value: u8) -> Self {
        match value {
            0 => Self::NoSync,
            1 => Self::Ptp,
            2 => Self::Gps,
            other => Self::Unknown(other),
        }
    }

    pub fn wire(self) -> u8 {
        match self {
            Self::NoSync => 0,
            Self::Ptp => 1,
            Self::Gps => 2,
            Self::Unknown(value) => value,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::NoSync => "none",
            Self::Ptp => "PTP",
            Self::Gps => "GPS",
            Self::Unknown(_) => "unknown",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PacketHeader {
    pub version: u8,
    pub length: u16,
    pub time_interval: u16,
    pub dot_num: u16,
    pub udp_cnt: u16,
    pub frame_cnt: u8,
    pub data_type: u8,
    pub time_type: u8,
    pub crc32: u32,
    pub timestamp_ns: u64,
}

impl PacketHeader {
    /// Reads the header of `datagram`; only its size is checked here.
    pub fn parse(datagram: &[u8]) -> Result<Self, PacketFault> {
        let Some(bytes) = datagram.get(..HEADER_LEN) else {
            return Err(PacketFault::Short {
                len: datagram.len(),
            });
        };
        let u16_at = |at: usize| u16::from_le_bytes([bytes[at], bytes[at + 1]]);
        let mut crc = [0u8; 4];
        crc.copy_from_slice(&bytes[24..28]);
        let mut timestamp = [0u8; 8];
        timestamp.copy_from_slice(&bytes[28..36]);
        Ok(Self {
            version: bytes[0],
            length: u16_at(1),
            time_interval: u16_at(3),
            dot_num: u16_at(5),
            udp_cnt: u16_at(7),
            frame_cnt: bytes[9],
            data_type: bytes[10],
            time_type: bytes[11],
            crc32: u32::from_le_bytes(crc),
            timestamp_ns: u64::from_le_bytes(timestamp),
        })
    }

    /// Writes the header into the first [`HEADER_LEN`] bytes of `out` (reserved bytes zero).
    pub fn write(&self, out: &mut [u8; HEADER_LEN]) {
        out[0] = self.version;
        out[1..3].copy_from_slice(&self.length.to_le_bytes());
        out[3..5].copy_from_slice(&self.time_interval.to_le_bytes());
        out[5..7].copy_from_slice(&self.dot_num.to_le_bytes());
        out[7..9].copy_from_slice(&self.udp_cnt.to_le_bytes());
        out[9] = self.frame_cnt;
        out[10] = self.data_type;
        out[11] = self.time_type;
        out[12..24].fill(0);
        out[24..28].copy_from_slice(&self.crc32.to_le_bytes());
        out[28..36].copy_from_slice(&self.timestamp_ns.to_le_bytes());
    }

    /// Nanoseconds between two points, as Livox's ROS driver computes it
    /// (`time_interval * 100 / dot_num`).
    pub fn point_interval_ns(&self) -> u64 {
        if self.dot_num == 0 {
            return 0;
        }
        u64::from(self.time_interval) * 100 / u64::from(self.dot_num)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_fields_sit_at_the_documented_offsets() {
        let header = PacketHeader {
            version: 0,
            length: 0x0564,
            time_interval: 4800,
            dot_num: 96,
            udp_cnt: 0xBEEF,
            frame_cnt: 7,
            data_type: 1,
            time_type: 1,
            crc32: 0x1234_5678,
            timestamp_ns: 0x0102_0304_0506_0708,
        };
        let mut bytes = [0xFFu8; HEADER_LEN];
        header.write(&mut bytes);
        assert_eq!(bytes[1..3], [0x64, 0x05]);
        assert_eq!(bytes[7..9], [0xEF, 0xBE]);
        assert_eq!(bytes[9..12], [7, 1, 1]);
        assert!(bytes[12..24].iter().all(|&b| b == 0));
        assert_eq!(bytes[24..28], [0x78, 0x56, 0x34, 0x12]);
        assert_eq!(bytes[28], 0x08);
        assert_eq!(PacketHeader::parse(&bytes), Ok(header));
        assert_eq!(header.point_interval_ns(), 5000);
    }

    #[test]
    fn a_short_datagram_is_refused_with_its_length() {
        assert_eq!(
            PacketHeader::parse(&[0u8; 20]),
            Err(PacketFault::Short { len: 20 })
        );
    }
}
