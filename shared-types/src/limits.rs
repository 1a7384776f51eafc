//! Fixed capacities of the wire messages.

/// Points in one raw LiDAR packet (an Ouster OS1-128 packet of 16 columns fits exactly).
pub const PACKET_MAX_POINTS: usize = 2048;
/// Points in one assembled scan (`LidarScan`, `RegisteredScan`).
pub const SCAN_MAX_POINTS: usize = 24_000;
/// Azimuth bins of the high-resolution panorama (1 degree).
pub const PANORAMA_HI_WIDTH: usize = 360;
/// Elevation bins of the high-resolution panorama (1 degree).
pub const PANORAMA_HI_HEIGHT: usize = 180;
/// Azimuth bins of the network's panorama.
pub const PANORAMA_LO_WIDTH: usize = 80;
/// Elevation bins of the network's panorama.
pub const PANORAMA_LO_HEIGHT: usize = 40;
/// Samples in an uncertainty profile (dtheta down to 1 degree).
pub const UNCERTAINTY_MAX_SAMPLES: usize = 360;
/// Length of a service name in a status message.
pub const SERVICE_NAME_LEN: usize = 32;
