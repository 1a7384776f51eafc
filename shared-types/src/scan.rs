use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::{Trace, SCAN_MAX_POINTS};

/// A filtered LiDAR return in the LiDAR frame with its own time and rotor angle.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct ScanPoint {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub intensity: f32,
    /// Time of the point after the scan's `start_time_ns`.
    pub offset_ns: u32,
    /// Rotor angle at the point's time, wrapped to `[0, 2 pi)`.
    pub rotor_angle: f32,
}

/// Flags of a [`LidarScan`].
pub mod scan_flags {
    /// Some points' rotor angles were held or extrapolated past the encoder samples.
    pub const ROTOR_EXTRAPOLATED: u32 = 1 << 0;
    /// More points arrived than `SCAN_MAX_POINTS`; the rest were dropped.
    pub const OVERFLOW: u32 = 1 << 1;
    /// The scan was closed before its period ended (shutdown or a gap in the stream).
    pub const PARTIAL: u32 = 1 << 2;
    /// No encoder sample was available: rotor angles are zero.
    pub const NO_ENCODER: u32 = 1 << 3;
}

/// One assembled LiDAR scan (`lidar/scan`): the returns of one scan period, filtered, in
/// time order, each with its time offset and rotor angle.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct LidarScan {
    pub trace: Trace,
    pub start_time_ns: u64,
    pub end_time_ns: u64,
    pub sensor_id: u32,
    /// Number of valid entries in `points`.
    pub len: u32,
    /// Bits of [`scan_flags`].
    pub flags: u32,
    /// Returns dropped because a coordinate was NaN or infinite.
    pub dropped_nonfinite: u32,
    /// Returns dropped inside the blind zone (including "no return" at the origin).
    pub dropped_blind: u32,
    /// Returns dropped beyond the maximum range.
    pub dropped_far: u32,
    /// Returns dropped because the scan was full.
    pub dropped_overflow: u32,
    /// Returns dropped because they arrived after their scan was published.
    pub dropped_late: u32,
    pub points: [ScanPoint; SCAN_MAX_POINTS],
}

impl LidarScan {
    pub fn points(&self) -> &[ScanPoint] {
        &self.points[..(self.len as usize).min(SCAN_MAX_POINTS)]
    }
}
