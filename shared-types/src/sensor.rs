//! Raw sensor data as a driver, the simulator or replay publishes it (`sensor/*`).

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::{Trace, PACKET_MAX_POINTS};

/// One LiDAR return in the sensor frame, as the driver reports it. A driver marks "no
/// return" with NaN or with the origin; ingest filters both.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct RawLidarPoint {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub intensity: f32,
    /// Time of this point after the packet's `time_ns`.
    pub offset_ns: u32,
    /// Driver-specific tag (Livox: return number and confidence; Ouster: ring).
    pub tag: u32,
}

/// A packet of LiDAR returns (`sensor/lidar`). Packets of one sensor arrive in time order;
/// ingest assembles them into scans.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct LidarPacket {
    pub trace: Trace,
    /// Sensor time of the packet; each point adds its `offset_ns`.
    pub time_ns: u64,
    pub sensor_id: u32,
    /// Number of valid entries in `points`.
    pub len: u32,
    pub points: [RawLidarPoint; PACKET_MAX_POINTS],
}

impl LidarPacket {
    pub fn points(&self) -> &[RawLidarPoint] {
        &self.points[..(self.len as usize).min(PACKET_MAX_POINTS)]
    }
}

/// Standard gravity in m/s^2 (exact by definition): one [`AccelUnit::StandardGravity`].
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// Unit of a raw accelerometer reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum AccelUnit {
    MetersPerSecond2 = 0,
    /// Standard gravity, as the Livox built-in IMU reports.
    StandardGravity = 1,
}

/// Unit of a raw gyroscope reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum GyroUnit {
    RadiansPerSecond = 0,
    DegreesPerSecond = 1,
}

/// One IMU sample as the driver reports it (`sensor/imu`), in the IMU (body) frame.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct RawImu {
    pub trace: Trace,
    pub time_ns: u64,
    pub accel: [f64; 3],
    pub gyro: [f64; 3],
    /// An [`AccelUnit`] as `u32`.
    pub accel_unit: u32,
    /// A [`GyroUnit`] as `u32`.
    pub gyro_unit: u32,
}

/// One rotor encoder reading (`sensor/encoder`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct RawEncoder {
    pub trace: Trace,
    pub time_ns: u64,
    /// Absolute position in `[0, ticks_per_rev)`.
    pub ticks: u32,
    pub ticks_per_rev: u32,
}
