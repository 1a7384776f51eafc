//! How AEOS messages are stored in MCAP.
//!
//! A raw channel per topic: the channel's topic is the bus topic (`lidar/scan`), its message
//! encoding [`RAW_MESSAGE_ENCODING`], its schema named by the type (`aeos.LidarScan`) with
//! encoding [`RAW_SCHEMA_ENCODING`] and a short text that gives the type's size. A message is
//! the little-endian bytes of the `#[repr(C)]` struct, cut after its used length (the last
//! valid point of a scan); the bytes left out are zero. Log time is the message's sensor time
//! (`Message::time_ns`), publish time the recorder's `CLOCK_MONOTONIC` at receipt.
//!
//! Viewing channels carry Foxglove schemas under [`VIEW_PREFIX`] + topic:
//! `foxglove.PointCloud` for scans, `foxglove.RawImage` (32FC1) for panoramas,
//! `foxglove.PoseInFrame` and `foxglove.FrameTransform` for odometry.

use aeos_types::MessageKind;

pub const RAW_MESSAGE_ENCODING: &str = "aeos-raw";
pub const RAW_SCHEMA_ENCODING: &str = "aeos-raw-layout";
pub const PROFILE: &str = "aeos";
pub const VIEW_PREFIX: &str = "foxglove/";
/// Version of the raw layout; bumped whenever a message struct changes.
pub const LAYOUT_VERSION: u32 = 1;

/// The schema text of a raw channel.
pub fn raw_schema(kind: MessageKind) -> String {
    format!(
        "type={}\nsize={}\nalign={}\nversion={LAYOUT_VERSION}\n\
         layout=repr(C) little-endian bytes, cut after the used length; the rest is zero\n",
        kind.type_name(),
        kind.size(),
        kind.align()
    )
}

/// The `size=` of a raw schema text.
pub fn schema_size(schema: &[u8]) -> Option<usize> {
    let text = std::str::from_utf8(schema).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("size="))
        .and_then(|v| v.trim().parse().ok())
}
