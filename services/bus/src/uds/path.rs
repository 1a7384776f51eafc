//! Where the sockets of a domain live.

use std::path::PathBuf;

use crate::BusError;

/// The directory of a domain's topic sockets, in this user's private directory
/// ([`crate::user_space`]), where every process of the user finds it.
pub(crate) fn socket_dir(domain: &str) -> Result<PathBuf, BusError> {
    Ok(crate::user_space::user_space()?.socket_dir(domain))
}

/// The socket of a topic: its name with `/` replaced by `_`, e.g. `lidar_scan.sock`.
pub(crate) fn socket_path(domain: &str, topic: &str) -> Result<PathBuf, BusError> {
    Ok(socket_dir(domain)?.join(format!("{}.sock", topic.replace('/', "_"))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_topic_has_one_socket_per_domain() {
        let path = socket_path("aeos", "lidar/scan").unwrap();
        assert!(
            path.ends_with("uds-aeos/lidar_scan.sock"),
            "{}",
            path.display()
        );
        assert_ne!(
            socket_path("a", "imu").unwrap(),
            socket_path("b", "imu").unwrap(),
            "domains are apart"
        );
    }
}
