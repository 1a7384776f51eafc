//! What the bus's integration tests share.

use aeos_bus::{Bus, BusConfig};

/// Closes the domain after the bus (declared later, so dropped earlier) is gone, and checks
/// that nothing was left behind.
pub struct DomainGuard(pub BusConfig);

impl Drop for DomainGuard {
    fn drop(&mut self) {
        let left = Bus::close_domain(&self.0).expect("close");
        if !std::thread::panicking() {
            assert!(left.is_empty(), "left behind: {left:?}");
        }
    }
}
