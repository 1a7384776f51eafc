//! Synchronisation in tests by condition, never by a fixed sleep.

use std::time::{Duration, Instant};

/// Waits until `predicate` holds, checking it every `poll`; panics with `what` after
/// `timeout`.
pub fn wait_until(
    what: &str,
    timeout: Duration,
    poll: Duration,
    mut predicate: impl FnMut() -> bool,
) {
    let deadline = Instant::now() + timeout;
    while !predicate() {
        assert!(
            Instant::now() < deadline,
            "timed out after {timeout:?} waiting for {what}"
        );
        std::thread::sleep(poll);
    }
}
