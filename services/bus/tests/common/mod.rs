//! What the bus's integration tests share.

use std::time::Duration;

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

/// Waits until `predicate` holds, polling every millisecond; panics with `what` after
/// `timeout`.
#[allow(dead_code)]
pub fn wait_until(what: &str, timeout: Duration, predicate: impl FnMut() -> bool) {
    aeos_testkit::wait_until(what, timeout, Duration::from_millis(1), predicate);
}
