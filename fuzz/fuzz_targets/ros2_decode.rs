//! The CDR and PointCloud2 decoding of `aeos import-bag` on arbitrary bytes: every message
//! type it reads, and a cloud's layout and points under each time convention.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    aeos_replay::ros2::decode_untrusted(data);
});
