//! What the bus's integration tests share.

use std::time::{Duration, Instant};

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
pub fn wait_until(what: &str, timeout: Duration, mut predicate: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !predicate() {
        assert!(
            Instant::now() < deadline,
            "timed out after {timeout:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}
