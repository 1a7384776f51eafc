//! The messages of protocol version 1 (`docs/rotor-link.md`): a 4-byte header (version,
//! type, sequence number) and a fixed-size little-endian body per type. Encoding writes into
//! a caller buffer; decoding checks the version, the type and the exact length.

/// The protocol version this crate speaks.
pub const PROTOCOL_VERSION: u8 = 1;
/// Bytes of the header: version u8, type u8, sequence u16.
pub const HEADER_LEN: usize = 4;

/// Message type codes. MCU-to-host types have the high bit clear, host-to-MCU types set.
pub mod kind {
    pub const ENCODER: u8 = 0x01;
    pub const IMU: u8 = 0x02;
    pub const MCU_HEARTBEAT: u8 = 0x03;
    pub const SYNC_REPLY: u8 = 0x04;
    pub const MOTOR_SPEED: u8 = 0x81;
    pub const SYNC_REQUEST: u8 = 0x82;
    pub const HOST_HEARTBEAT: u8 = 0x83;
}

/// Bits of [`McuHeartbeat::status`].
pub mod status {
    /// No valid `MotorSpeed` within the watchdog period (or none since boot): the motor is
    /// held at the safe speed.
    pub const WATCHDOG_TRIPPED: u32 = 1 << 0;
    /// The motor driver reports a fault (overcurrent, overtemperature, stall).
    pub const MOTOR_FAULT: u32 = 1 << 1;
    /// The encoder cannot be read (no magnet, bus error); encoder frames stop.
    pub const ENCODER_FAULT: u32 = 1 << 2;
    /// An IMU is fitted and `Imu` frames are sent.
    pub const IMU_PRESENT: u32 = 1 << 3;
    /// The last `MotorSpeed` was beyond the motor's limit and was clamped.
    pub const SPEED_CLAMPED: u32 = 1 << 4;
    /// The last `MotorSpeed` was not finite and was ignored.
    pub const COMMAND_REJECTED: u32 = 1 << 5;
}

/// The header of every payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    pub version: u8,
    pub kind: u8,
    pub seq: u16,
}

/// `Encoder` (0x01, MCU to host): one absolute encoder reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Encoder {
    /// MCU time of the reading, microseconds.
    pub mcu_time_us: u64,
    /// Absolute position in `[0, ticks_per_rev)`.
    pub ticks: u32,
    pub ticks_per_rev: u32,
    /// The MCU's own speed estimate, milliradians per second.
    pub speed_mrad_s: i32,
}

/// `Imu` (0x02, MCU to host): one IMU sample in the IMU frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imu {
    pub mcu_time_us: u64,
    /// Specific force, m/s².
    pub accel: [f32; 3],
    /// Angular rate, rad/s.
    pub gyro: [f32; 3],
}

/// `Heartbeat` (0x03, MCU to host), 10 Hz.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct McuHeartbeat {
    pub mcu_time_us: u64,
    /// [`status`] bits.
    pub status: u32,
    /// Sequence number of the last valid `MotorSpeed` received (0 before the first).
    pub last_command_seq: u16,
    /// Frames the MCU dropped for a bad CRC or broken COBS since boot.
    pub rx_crc_errors: u32,
    /// Frames the MCU dropped for an unknown version, type or a wrong length since boot.
    pub rx_dropped: u32,
}

/// `SyncReply` (0x04, MCU to host): the answer to a `SyncRequest`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncReply {
    /// `host_time_ns` of the request, echoed.
    pub host_time_ns: u64,
    /// MCU time when the request's frame was complete, µs.
    pub mcu_rx_time_us: u64,
    /// MCU time when this reply was handed to the USB peripheral, µs.
    pub mcu_tx_time_us: u64,
}

/// `MotorSpeed` (0x81, host to MCU): the commanded rotor speed. Feeds the watchdog.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorSpeed {
    /// Host monotonic time when the command was sent, ns.
    pub host_time_ns: u64,
    pub angular_velocity_rad_s: f32,
}

/// `SyncRequest` (0x82, host to MCU).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncRequest {
    /// Host monotonic time when the request was sent, ns.
    pub host_time_ns: u64,
}

/// `Heartbeat` (0x83, host to MCU), 10 Hz. Does not feed the motor watchdog.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HostHeartbeat {
    pub host_time_ns: u64,
    /// Frames the host dropped for a bad CRC or broken COBS since the link started.
    pub rx_crc_errors: u32,
}

/// A message from the MCU to the host.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Up {
    Encoder(Encoder),
    Imu(Imu),
    Heartbeat(McuHeartbeat),
    SyncReply(SyncReply),
}

/// A message from the host to the MCU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Down {
    MotorSpeed(MotorSpeed),
    SyncRequest(SyncRequest),
    Heartbeat(HostHeartbeat),
}

/// Why a payload is not a message of this direction and version.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MessageError {
    #[error("payload of {len} bytes is shorter than the {HEADER_LEN}-byte header")]
    Short { len: usize },
    #[error("protocol version {version} (this side speaks {PROTOCOL_VERSION})")]
    UnknownVersion { version: u8 },
    #[error("unknown message type {kind:#04x}")]
    UnknownType { kind: u8, seq: u16 },
    #[error("message type {kind:#04x} needs {expected} payload bytes, got {got}")]
    BadLength {
        kind: u8,
        seq: u16,
        expected: usize,
        got: usize,
    },
    #[error("output buffer of {have} bytes is smaller than the {need}-byte message")]
    BufferTooSmall { need: usize, have: usize },
}

/// Body sizes in bytes (the payload is [`HEADER_LEN`] more).
pub mod body_len {
    pub const ENCODER: usize = 20;
    pub const IMU: usize = 32;
    pub const MCU_HEARTBEAT: usize = 24;
    pub const SYNC_REPLY: usize = 24;
    pub const MOTOR_SPEED: usize = 12;
    pub const SYNC_REQUEST: usize = 8;
    pub const HOST_HEARTBEAT: usize = 12;
}

/// Largest payload of any message.
pub const MAX_MESSAGE_LEN: usize = HEADER_LEN + body_len::IMU;

/// Little-endian field writer over a body slice of the exact size.
struct W<'a>(&'a mut [u8], usize);

impl W<'_> {
    fn put(&mut self, bytes: &[u8]) -> &mut Self {
        self.0[self.1..self.1 + bytes.len()].copy_from_slice(bytes);
        self.1 += bytes.len();
        self
    }
}

/// Little-endian field reader over a body slice whose length was checked.
struct R<'a>(&'a [u8], usize);

impl R<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.0[self.1..self.1 + N]);
        self.1 += N;
        a
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn f32x3(&mut self) -> [f32; 3] {
        [self.f32(), self.f32(), self.f32()]
    }
}

/// Writes header and body; `body` fills exactly `len` bytes.
fn encode_with(
    kind: u8,
    seq: u16,
    len: usize,
    out: &mut [u8],
    body: impl FnOnce(&mut W),
) -> Result<usize, MessageError> {
    let need = HEADER_LEN + len;
    if out.len() < need {
        return Err(MessageError::BufferTooSmall {
            need,
            have: out.len(),
        });
    }
    out[0] = PROTOCOL_VERSION;
    out[1] = kind;
    out[2..4].copy_from_slice(&seq.to_le_bytes());
    let mut w = W(&mut out[HEADER_LEN..need], 0);
    body(&mut w);
    debug_assert_eq!(w.1, len, "body of type {kind:#04x}");
    Ok(need)
}

/// Reads and checks the header: the version must be [`PROTOCOL_VERSION`].
pub fn decode_header(payload: &[u8]) -> Result<Header, MessageError> {
    if payload.len() < HEADER_LEN {
        return Err(MessageError::Short { len: payload.len() });
    }
    let header = Header {
        version: payload[0],
        kind: payload[1],
        seq: u16::from_le_bytes([payload[2], payload[3]]),
    };
    if header.version != PROTOCOL_VERSION {
        return Err(MessageError::UnknownVersion {
            version: header.version,
        });
    }
    Ok(header)
}

/// The body after checking that the payload is exactly `HEADER_LEN + expected` bytes.
fn body<'a>(header: &Header, payload: &'a [u8], expected: usize) -> Result<R<'a>, MessageError> {
    if payload.len() != HEADER_LEN + expected {
        return Err(MessageError::BadLength {
            kind: header.kind,
            seq: header.seq,
            expected: HEADER_LEN + expected,
            got: payload.len(),
        });
    }
    Ok(R(&payload[HEADER_LEN..], 0))
}

impl Up {
    pub fn kind(&self) -> u8 {
        match self {
            Up::Encoder(_) => kind::ENCODER,
            Up::Imu(_) => kind::IMU,
            Up::Heartbeat(_) => kind::MCU_HEARTBEAT,
            Up::SyncReply(_) => kind::SYNC_REPLY,
        }
    }

    /// Writes the payload (header and body) into `out`; returns its length.
    pub fn encode(&self, seq: u16, out: &mut [u8]) -> Result<usize, MessageError> {
        match self {
            Up::Encoder(m) => encode_with(kind::ENCODER, seq, body_len::ENCODER, out, |w| {
                w.put(&m.mcu_time_us.to_le_bytes())
                    .put(&m.ticks.to_le_bytes())
                    .put(&m.ticks_per_rev.to_le_bytes())
                    .put(&m.speed_mrad_s.to_le_bytes());
            }),
            Up::Imu(m) => encode_with(kind::IMU, seq, body_len::IMU, out, |w| {
                w.put(&m.mcu_time_us.to_le_bytes());
                for v in m.accel.iter().chain(&m.gyro) {
                    w.put(&v.to_le_bytes());
                }
            }),
            Up::Heartbeat(m) => encode_with(
                kind::MCU_HEARTBEAT,
                seq,
                body_len::MCU_HEARTBEAT,
                out,
                |w| {
                    w.put(&m.mcu_time_us.to_le_bytes())
                        .put(&m.status.to_le_bytes())
                        .put(&m.last_command_seq.to_le_bytes())
                        .put(&[0, 0])
                        .put(&m.rx_crc_errors.to_le_bytes())
                        .put(&m.rx_dropped.to_le_bytes());
                },
            ),
            Up::SyncReply(m) => {
                encode_with(kind::SYNC_REPLY, seq, body_len::SYNC_REPLY, out, |w| {
                    w.put(&m.host_time_ns.to_le_bytes())
                        .put(&m.mcu_rx_time_us.to_le_bytes())
                        .put(&m.mcu_tx_time_us.to_le_bytes());
                })
            }
        }
    }

    /// Decodes a payload; a host-to-MCU type is unknown here.
    pub fn decode(payload: &[u8]) -> Result<(Header, Up), MessageError> {
        let h = decode_header(payload)?;
        let m = match h.kind {
            kind::ENCODER => {
                let mut r = body(&h, payload, body_len::ENCODER)?;
                Up::Encoder(Encoder {
                    mcu_time_us: r.u64(),
                    ticks: r.u32(),
                    ticks_per_rev: r.u32(),
                    speed_mrad_s: r.i32(),
                })
            }
            kind::IMU => {
                let mut r = body(&h, payload, body_len::IMU)?;
                Up::Imu(Imu {
                    mcu_time_us: r.u64(),
                    accel: r.f32x3(),
                    gyro: r.f32x3(),
                })
            }
            kind::MCU_HEARTBEAT => {
                let mut r = body(&h, payload, body_len::MCU_HEARTBEAT)?;
                let mcu_time_us = r.u64();
                let status = r.u32();
                let last_command_seq = r.u16();
                let _reserved = r.u16();
                Up::Heartbeat(McuHeartbeat {
                    mcu_time_us,
                    status,
                    last_command_seq,
                    rx_crc_errors: r.u32(),
                    rx_dropped: r.u32(),
                })
            }
            kind::SYNC_REPLY => {
                let mut r = body(&h, payload, body_len::SYNC_REPLY)?;
                Up::SyncReply(SyncReply {
                    host_time_ns: r.u64(),
                    mcu_rx_time_us: r.u64(),
                    mcu_tx_time_us: r.u64(),
                })
            }
            k => {
                return Err(MessageError::UnknownType {
                    kind: k,
                    seq: h.seq,
                })
            }
        };
        Ok((h, m))
    }
}

impl Down {
    pub fn kind(&self) -> u8 {
        match self {
            Down::MotorSpeed(_) => kind::MOTOR_SPEED,
            Down::SyncRequest(_) => kind::SYNC_REQUEST,
            Down::Heartbeat(_) => kind::HOST_HEARTBEAT,
        }
    }

    /// Writes the payload (header and body) into `out`; returns its length.
    pub fn encode(&self, seq: u16, out: &mut [u8]) -> Result<usize, MessageError> {
        match self {
            Down::MotorSpeed(m) => {
                encode_with(kind::MOTOR_SPEED, seq, body_len::MOTOR_SPEED, out, |w| {
                    w.put(&m.host_time_ns.to_le_bytes())
                        .put(&m.angular_velocity_rad_s.to_le_bytes());
                })
            }
            Down::SyncRequest(m) => {
                encode_with(kind::SYNC_REQUEST, seq, body_len::SYNC_REQUEST, out, |w| {
                    w.put(&m.host_time_ns.to_le_bytes());
                })
            }
            Down::Heartbeat(m) => encode_with(
                kind::HOST_HEARTBEAT,
                seq,
                body_len::HOST_HEARTBEAT,
                out,
                |w| {
                    w.put(&m.host_time_ns.to_le_bytes())
                        .put(&m.rx_crc_errors.to_le_bytes());
                },
            ),
        }
    }

    /// Decodes a payload; an MCU-to-host type is unknown here.
    pub fn decode(payload: &[u8]) -> Result<(Header, Down), MessageError> {
        let h = decode_header(payload)?;
        let m = match h.kind {
            kind::MOTOR_SPEED => {
                let mut r = body(&h, payload, body_len::MOTOR_SPEED)?;
                Down::MotorSpeed(MotorSpeed {
                    host_time_ns: r.u64(),
                    angular_velocity_rad_s: r.f32(),
                })
            }
            kind::SYNC_REQUEST => {
                let mut r = body(&h, payload, body_len::SYNC_REQUEST)?;
                Down::SyncRequest(SyncRequest {
                    host_time_ns: r.u64(),
                })
            }
            kind::HOST_HEARTBEAT => {
                let mut r = body(&h, payload, body_len::HOST_HEARTBEAT)?;
                Down::Heartbeat(HostHeartbeat {
                    host_time_ns: r.u64(),
                    rx_crc_errors: r.u32(),
                })
            }
            k => {
                return Err(MessageError::UnknownType {
                    kind: k,
                    seq: h.seq,
                })
            }
        };
        Ok((h, m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ups() -> Vec<Up> {
        vec![
            Up::Encoder(Encoder {
                mcu_time_us: 0x0102_0304_0506_0708,
                ticks: 4095,
                ticks_per_rev: 4096,
                speed_mrad_s: -4000,
            }),
            Up::Imu(Imu {
                mcu_time_us: 17,
                accel: [0.1, -9.81, 3.5e-3],
                gyro: [f32::MIN_POSITIVE, -0.0, 1e6],
            }),
            Up::Heartbeat(McuHeartbeat {
                mcu_time_us: u64::MAX,
                status: status::WATCHDOG_TRIPPED | status::IMU_PRESENT,
                last_command_seq: 65535,
                rx_crc_errors: 7,
                rx_dropped: u32::MAX,
            }),
            Up::SyncReply(SyncReply {
                host_time_ns: 1_234_567_890_123,
                mcu_rx_time_us: 42,
                mcu_tx_time_us: 43,
            }),
        ]
    }

    fn downs() -> Vec<Down> {
        vec![
            Down::MotorSpeed(MotorSpeed {
                host_time_ns: 99,
                angular_velocity_rad_s: -4.25,
            }),
            Down::SyncRequest(SyncRequest {
                host_time_ns: u64::MAX - 1,
            }),
            Down::Heartbeat(HostHeartbeat {
                host_time_ns: 5,
                rx_crc_errors: 3,
            }),
        ]
    }

    #[test]
    fn every_message_round_trips_with_its_header() {
        let mut buf = [0u8; 64];
        for (i, m) in ups().into_iter().enumerate() {
            let seq = 65_000u16.wrapping_add(i as u16 * 200);
            let n = m.encode(seq, &mut buf).unwrap();
            assert!(n <= MAX_MESSAGE_LEN);
            let (h, back) = Up::decode(&buf[..n]).unwrap();
            assert_eq!(
                h,
                Header {
                    version: 1,
                    kind: m.kind(),
                    seq
                }
            );
            assert_eq!(back, m);
        }
        for (i, m) in downs().into_iter().enumerate() {
            let seq = i as u16;
            let n = m.encode(seq, &mut buf).unwrap();
            let (h, back) = Down::decode(&buf[..n]).unwrap();
            assert_eq!(
                h,
                Header {
                    version: 1,
                    kind: m.kind(),
                    seq
                }
            );
            assert_eq!(back, m);
        }
    }

    #[test]
    fn sizes_and_offsets_are_the_documented_ones() {
        let mut buf = [0u8; 64];
        let expect = [24, 36, 28, 28];
        for (m, len) in ups().iter().zip(expect) {
            assert_eq!(m.encode(1, &mut buf).unwrap(), len, "{m:?}");
        }
        let expect = [16, 12, 16];
        for (m, len) in downs().iter().zip(expect) {
            assert_eq!(m.encode(1, &mut buf).unwrap(), len, "{m:?}");
        }
        // Encoder: ticks at offset 12, ticks_per_rev at 16, speed at 20.
        let n = ups()[0].encode(0x1234, &mut buf).unwrap();
        assert_eq!(&buf[..4], &[1, 0x01, 0x34, 0x12]);
        assert_eq!(&buf[4..12], &0x0102_0304_0506_0708u64.to_le_bytes());
        assert_eq!(&buf[12..16], &4095u32.to_le_bytes());
        assert_eq!(&buf[16..20], &4096u32.to_le_bytes());
        assert_eq!(&buf[20..n], &(-4000i32).to_le_bytes());
        // MotorSpeed: the speed at offset 12.
        downs()[0].encode(0, &mut buf).unwrap();
        assert_eq!(&buf[12..16], &(-4.25f32).to_le_bytes());
    }

    #[test]
    fn strict_length_version_and_type_checks() {
        let mut buf = [0u8; 64];
        for m in ups() {
            let n = m.encode(9, &mut buf).unwrap();
            for len in 0..n {
                assert!(Up::decode(&buf[..len]).is_err(), "{m:?} cut to {len}");
            }
            assert!(matches!(
                Up::decode(&buf[..n + 1]),
                Err(MessageError::BadLength { expected, got, .. }) if expected == n && got == n + 1
            ));
            // The other direction does not know these types.
            assert!(matches!(
                Down::decode(&buf[..n]),
                Err(MessageError::UnknownType { seq: 9, .. })
            ));
        }
        let n = ups()[0].encode(9, &mut buf).unwrap();
        buf[0] = 2;
        assert_eq!(
            Up::decode(&buf[..n]),
            Err(MessageError::UnknownVersion { version: 2 })
        );
        buf[0] = 1;
        buf[1] = 0x7E;
        assert_eq!(
            Up::decode(&buf[..n]),
            Err(MessageError::UnknownType { kind: 0x7E, seq: 9 })
        );
        let mut small = [0u8; 10];
        assert_eq!(
            ups()[0].encode(0, &mut small),
            Err(MessageError::BufferTooSmall { need: 24, have: 10 })
        );
    }
}
