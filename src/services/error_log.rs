use aeos_types::InputErrors;

/// Logs bad-input errors without flooding: the first few in full, then every 1000th.
#[derive(Debug, Default)]
pub struct ErrorLog {
    count: u64,
}

impl ErrorLog {
    const SHOWN: u64 = 10;

    pub fn count(&self) -> u64 {
        self.count
    }
}

impl InputErrors for ErrorLog {
    fn report(&mut self, topic: &str, error: &dyn std::fmt::Display) {
        self.count += 1;
        if self.count <= Self::SHOWN || self.count.is_multiple_of(1000) {
            tracing::warn!("{topic}: {error} (bad input #{}; skipped)", self.count);
        }
    }
}
