use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::{Trace, PANORAMA_HI_HEIGHT, PANORAMA_HI_WIDTH, PANORAMA_LO_HEIGHT, PANORAMA_LO_WIDTH};

/// Panoramic depth maps centred on the body (`map/panorama`).
///
/// Pixel (u, v) covers azimuth `u / W * 2 pi - pi` and elevation `pi/2 - v / H * pi` (row
/// major, v down); each pixel holds the shortest range in its bin, 0 where nothing was seen.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct Panorama {
    pub trace: Trace,
    pub time_ns: u64,
    /// `world_from_body` at `time_ns`: position, then quaternion x, y, z, w.
    pub body_position: [f64; 3],
    pub body_orientation: [f64; 4],
    pub depth_hi: [f32; PANORAMA_HI_WIDTH * PANORAMA_HI_HEIGHT],
    /// Unit surface normal per high-resolution pixel in the body frame (0 where unknown).
    pub normal_hi: [[f32; 3]; PANORAMA_HI_WIDTH * PANORAMA_HI_HEIGHT],
    pub depth_lo: [f32; PANORAMA_LO_WIDTH * PANORAMA_LO_HEIGHT],
}
