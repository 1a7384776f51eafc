//! Where the sockets of a domain live.

use std::path::PathBuf;

/// `/tmp/aeos-<domain>-uds`: the directory of a domain's topic sockets (a fixed place, not
/// `$TMPDIR`, so that every process of the domain finds it).
pub(crate) fn socket_dir(domain: &str) -> PathBuf {
    PathBuf::from(format!("/tmp/aeos-{domain}-uds"))
}

/// The socket of a topic: its name with `/` replaced by `_`, e.g. `lidar_scan.sock`.
pub(crate) fn socket_path(domain: &str, topic: &str) -> PathBuf {
    socket_dir(domain).join(format!("{}.sock", topic.replace('/', "_")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_topic_has_one_socket_per_domain() {
        assert_eq!(
            socket_path("aeos", "lidar/scan"),
            PathBuf::from("/tmp/aeos-aeos-uds/lidar_scan.sock")
        );
        assert_ne!(
            socket_path("a", "imu"),
            socket_path("b", "imu"),
            "domains are apart"
        );
    }
}
