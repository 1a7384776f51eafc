use std::collections::HashMap;

use aeos_types::ServiceStatus;

use super::child::SupervisedChild;

/// The newest status each service published.
#[derive(Default)]
pub struct StatusTable {
    latest: HashMap<String, ServiceStatus>,
}

impl StatusTable {
    pub fn update(&mut self, status: &ServiceStatus) {
        self.latest
            .insert(status.name.as_str().to_string(), *status);
    }

    /// The newest status of service `name`, if it has published one.
    pub fn get(&self, name: &str) -> Option<&ServiceStatus> {
        self.latest.get(name)
    }

    /// `ingest      alive pid 123 restarts 1 in 400 out 120 drops 0 gaps 3 errors 0`
    pub fn line(&self, child: &SupervisedChild) -> String {
        let state = match child.pid() {
            Some(pid) => format!("alive pid {pid}"),
            None => format!(
                "down ({})",
                child.last_exit.as_deref().unwrap_or("not started")
            ),
        };
        let counters = match self.latest.get(&child.name) {
            Some(s) => format!(
                "in {} out {} drops {} gaps {} errors {}",
                s.messages_in, s.messages_out, s.drops, s.sequence_gaps, s.input_errors
            ),
            None => "no status yet".to_string(),
        };
        format!(
            "{:<12} {state} restarts {} {counters}",
            child.name, child.restarts
        )
    }
}
