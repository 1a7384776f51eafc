//! The control protocol (`LivoxLidarCmdPacket`, on the sensor's command port 56100): a
//! 24-byte header, then the data.
//!
//! | offset | field | type |
//! |---:|---|---|
//! | 0 | sof | u8 (0xAA) |
//! | 1 | version | u8 (0) |
//! | 2 | length (header and data) | u16 |
//! | 4 | seq_num | u32 |
//! | 8 | cmd_id | u16 |
//! | 10 | cmd_type (0 command, 1 acknowledgement) | u8 |
//! | 11 | sender_type (0 host, 1 LiDAR) | u8 |
//! | 12 | reserved | 6 bytes |
//! | 18 | crc16_h, CRC-16/CCITT-FALSE of bytes 0..18 | u16 |
//! | 20 | crc32_d, CRC-32 of the data (0 without data) | u32 |
//!
//! Settings go in a "parameter configuration" command (cmd_id 0x0100) as key-value pairs:
//! `key_num: u16, reserved: u16`, then per pair `key: u16, length: u16, value`. Its
//! acknowledgement is `ret_code: u8, error_key: u16`.

use std::net::Ipv4Addr;

use crate::crc::{crc16_ccitt, crc32};
use crate::header::DataType;

pub const SOF: u8 = 0xAA;
pub const CONTROL_VERSION: u8 = 0;
pub const CONTROL_HEADER_LEN: usize = 24;
/// `kCommandIDLidarWorkModeControl`: set parameters by key.
pub const CMD_SET_PARAMETERS: u16 = 0x0100;
pub const CMD_TYPE_COMMAND: u8 = 0;
pub const CMD_TYPE_ACK: u8 = 1;
pub const SENDER_HOST: u8 = 0;
pub const SENDER_LIDAR: u8 = 1;

pub const KEY_PCL_DATA_TYPE: u16 = 0x0000;
pub const KEY_POINT_DATA_HOST: u16 = 0x0006;
pub const KEY_IMU_DATA_HOST: u16 = 0x0007;
pub const KEY_WORK_MODE: u16 = 0x001A;
pub const KEY_IMU_DATA_EN: u16 = 0x001C;
/// `kLivoxLidarNormal`: sampling and sending.
pub const WORK_MODE_NORMAL: u8 = 0x01;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    #[error("control frame of {len} bytes is shorter than its 24-byte header")]
    Short { len: usize },
    #[error("control frame starts with {sof:#04x}, not 0xAA")]
    BadSof { sof: u8 },
    #[error("control protocol version {version}, expected 0")]
    WrongVersion { version: u8 },
    #[error("control frame says {declared} bytes, {received} arrived")]
    LengthMismatch { declared: u16, received: usize },
    #[error("control header CRC-16 {carried:#06x}, {computed:#06x} computed")]
    HeaderCrc { carried: u16, computed: u16 },
    #[error("control data CRC-32 {carried:#010x}, {computed:#010x} computed")]
    DataCrc { carried: u32, computed: u32 },
    #[error("key-value list is malformed at byte {at}")]
    BadKeyValue { at: usize },
    #[error("acknowledgement of {len} bytes, expected 3")]
    BadAck { len: usize },
}

/// A parsed control frame; `data` borrows from the datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControlFrame<'a> {
    pub seq_num: u32,
    pub cmd_id: u16,
    pub cmd_type: u8,
    pub sender_type: u8,
    pub data: &'a [u8],
}

impl<'a> ControlFrame<'a> {
    /// Writes the frame into `out` (cleared first).
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        let length = (CONTROL_HEADER_LEN + self.data.len()) as u16;
        out.push(SOF);
        out.push(CONTROL_VERSION);
        out.extend_from_slice(&length.to_le_bytes());
        out.extend_from_slice(&self.seq_num.to_le_bytes());
        out.extend_from_slice(&self.cmd_id.to_le_bytes());
        out.push(self.cmd_type);
        out.push(self.sender_type);
        out.extend_from_slice(&[0; 6]);
        let crc16 = crc16_ccitt(&out[..18]);
        out.extend_from_slice(&crc16.to_le_bytes());
        let crc32_d = if self.data.is_empty() {
            0
        } else {
            crc32(self.data)
        };
        out.extend_from_slice(&crc32_d.to_le_bytes());
        out.extend_from_slice(self.data);
    }

    /// Checks every field the protocol lets us check.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, CommandError> {
        if bytes.len() < CONTROL_HEADER_LEN {
            return Err(CommandError::Short { len: bytes.len() });
        }
        let u16_at = |at: usize| u16::from_le_bytes([bytes[at], bytes[at + 1]]);
        let u32_at = |at: usize| {
            u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
        };
        if bytes[0] != SOF {
            return Err(CommandError::BadSof { sof: bytes[0] });
        }
        if bytes[1] != CONTROL_VERSION {
            return Err(CommandError::WrongVersion { version: bytes[1] });
        }
        let declared = u16_at(2);
        if usize::from(declared) != bytes.len() {
            return Err(CommandError::LengthMismatch {
                declared,
                received: bytes.len(),
            });
        }
        let (carried, computed) = (u16_at(18), crc16_ccitt(&bytes[..18]));
        if carried != computed {
            return Err(CommandError::HeaderCrc { carried, computed });
        }
        let data = &bytes[CONTROL_HEADER_LEN..];
        let (carried, computed) = (u32_at(20), if data.is_empty() { 0 } else { crc32(data) });
        if carried != computed {
            return Err(CommandError::DataCrc { carried, computed });
        }
        Ok(Self {
            seq_num: u32_at(4),
            cmd_id: u16_at(8),
            cmd_type: bytes[10],
            sender_type: bytes[11],
            data,
        })
    }
}

/// Where the sensor sends one of its streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HostAddress {
    pub host_ip: Ipv4Addr,
    pub host_port: u16,
    /// The sensor's own source port for the stream.
    pub lidar_port: u16,
}

/// The settings the driver makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    PointDataType(DataType),
    WorkModeNormal,
    ImuEnabled(bool),
    PointDataHost(HostAddress),
    ImuDataHost(HostAddress),
}

/// The data of a parameter-configuration command setting `settings`, into `out`.
pub fn encode_settings(settings: &[Setting], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&(settings.len() as u16).to_le_bytes());
    out.extend_from_slice(&[0, 0]);
    for setting in settings {
        let mut value = [0u8; 8];
        let (key, len) = match setting {
            Setting::PointDataType(data_type) => {
                value[0] = data_type.wire();
                (KEY_PCL_DATA_TYPE, 1)
            }
            Setting::WorkModeNormal => {
                value[0] = WORK_MODE_NORMAL;
                (KEY_WORK_MODE, 1)
            }
            Setting::ImuEnabled(on) => {
                value[0] = u8::from(*on);
                (KEY_IMU_DATA_EN, 1)
            }
            Setting::PointDataHost(address) | Setting::ImuDataHost(address) => {
                value[..4].copy_from_slice(&address.host_ip.octets());
                value[4..6].copy_from_slice(&address.host_port.to_le_bytes());
                value[6..8].copy_from_slice(&address.lidar_port.to_le_bytes());
                let key = if matches!(setting, Setting::PointDataHost(_)) {
                    KEY_POINT_DATA_HOST
                } else {
                    KEY_IMU_DATA_HOST
                };
                (key, 8)
            }
        };
        out.extend_from_slice(&key.to_le_bytes());
        out.extend_from_slice(&(len as u16).to_le_bytes());
        out.extend_from_slice(&value[..len]);
    }
}

/// The settings in a parameter-configuration command's data; keys we do not know are
/// returned as `Err(key)` so that the sensor's side can refuse them.
pub fn parse_settings(data: &[u8]) -> Result<Vec<Result<Setting, u16>>, CommandError> {
    let Some(head) = data.get(..4) else {
        return Err(CommandError::BadKeyValue { at: 0 });
    };
    let count = u16::from_le_bytes([head[0], head[1]]);
    let mut at = 4;
    let mut settings = Vec::with_capacity(usize::from(count));
    for _ in 0..count {
        let pair = data
            .get(at..at + 4)
            .ok_or(CommandError::BadKeyValue { at })?;
        let key = u16::from_le_bytes([pair[0], pair[1]]);
        let len = usize::from(u16::from_le_bytes([pair[2], pair[3]]));
        let value = data
            .get(at + 4..at + 4 + len)
            .ok_or(CommandError::BadKeyValue { at })?;
        let host = |v: &[u8]| HostAddress {
            host_ip: Ipv4Addr::new(v[0], v[1], v[2], v[3]),
            host_port: u16::from_le_bytes([v[4], v[5]]),
            lidar_port: u16::from_le_bytes([v[6], v[7]]),
        };
        let setting = match (key, len) {
            (KEY_PCL_DATA_TYPE, 1) => DataType::from_wire(value[0])
                .filter(|t| *t != DataType::Imu)
                .map(Setting::PointDataType)
                .ok_or(key),
            (KEY_WORK_MODE, 1) if value[0] == WORK_MODE_NORMAL => Ok(Setting::WorkModeNormal),
            (KEY_IMU_DATA_EN, 1) => Ok(Setting::ImuEnabled(value[0] != 0)),
            (KEY_POINT_DATA_HOST, 8) => Ok(Setting::PointDataHost(host(value))),
            (KEY_IMU_DATA_HOST, 8) => Ok(Setting::ImuDataHost(host(value))),
            _ => Err(key),
        };
        settings.push(setting);
        at += 4 + len;
    }
    Ok(settings)
}

/// The acknowledgement of a parameter-configuration command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SettingsAck {
    /// 0: success.
    pub ret_code: u8,
    /// The first key refused, when `ret_code` is not 0.
    pub error_key: u16,
}

impl SettingsAck {
    pub fn encode(&self) -> [u8; 3] {
        let key = self.error_key.to_le_bytes();
        [self.ret_code, key[0], key[1]]
    }

    pub fn parse(data: &[u8]) -> Result<Self, CommandError> {
        match data {
            [ret_code, k0, k1] => Ok(Self {
                ret_code: *ret_code,
                error_key: u16::from_le_bytes([*k0, *k1]),
            }),
            _ => Err(CommandError::BadAck { len: data.len() }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_settings_command_round_trips_and_its_crcs_are_checked() {
        let settings = [
            Setting::PointDataType(DataType::CartesianLow),
            Setting::PointDataHost(HostAddress {
                host_ip: Ipv4Addr::new(192, 168, 1, 5),
                host_port: 56301,
                lidar_port: 56300,
            }),
            Setting::ImuEnabled(true),
            Setting::WorkModeNormal,
        ];
        let mut data = Vec::new();
        encode_settings(&settings, &mut data);
        assert_eq!(data[..4], [4, 0, 0, 0]);
        let mut frame = Vec::new();
        ControlFrame {
            seq_num: 7,
            cmd_id: CMD_SET_PARAMETERS,
            cmd_type: CMD_TYPE_COMMAND,
            sender_type: SENDER_HOST,
            data: &data,
        }
        .encode(&mut frame);
        assert_eq!(frame.len(), CONTROL_HEADER_LEN + data.len());
        let parsed = ControlFrame::parse(&frame).unwrap();
        assert_eq!((parsed.seq_num, parsed.cmd_id), (7, CMD_SET_PARAMETERS));
        let back: Vec<Setting> = parse_settings(parsed.data)
            .unwrap()
            .into_iter()
            .map(|s| s.unwrap())
            .collect();
        assert_eq!(back, settings);

        let mut bad = frame.clone();
        bad[5] ^= 1;
        assert!(matches!(
            ControlFrame::parse(&bad),
            Err(CommandError::HeaderCrc { .. })
        ));
        let mut bad = frame.clone();
        *bad.last_mut().unwrap() ^= 1;
        assert!(matches!(
            ControlFrame::parse(&bad),
            Err(CommandError::DataCrc { .. })
        ));
        assert!(matches!(
            ControlFrame::parse(&frame[..30]),
            Err(CommandError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn a_truncated_key_value_list_is_refused() {
        let mut data = Vec::new();
        encode_settings(&[Setting::ImuEnabled(true)], &mut data);
        data.pop();
        assert!(matches!(
            parse_settings(&data),
            Err(CommandError::BadKeyValue { at: 4 })
        ));
        data[0] = 3;
        assert!(parse_settings(&data).is_err());
    }
}
