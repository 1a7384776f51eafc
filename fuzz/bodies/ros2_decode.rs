//! The CDR and PointCloud2 decoding of `aeos import-bag` on arbitrary bytes: every message
//! type it reads, and a cloud's layout and points under each time convention.

pub fn run(data: &[u8]) {
    aeos_replay::ros2::decode_untrusted(data);
}
