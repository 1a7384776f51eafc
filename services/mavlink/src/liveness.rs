//! Our HEARTBEAT (#0) once a period, and the autopilot's heartbeats: seen, or lost after
//! a timeout. Each change is logged once.

use mavlink::dialects::common::{MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA};

/// Our heartbeat: an onboard controller that is no autopilot, active.
pub fn heartbeat() -> HEARTBEAT_DATA {
    HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    }
}

/// Whether the autopilot is heard.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AutopilotState {
    /// No heartbeat yet.
    Unknown,
    /// A heartbeat came within the timeout, from this component.
    Seen { component_id: u8 },
    /// Heard once, silent for longer than the timeout since.
    Lost,
}

/// A change of [`AutopilotState`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    Seen { system_id: u8, component_id: u8 },
    Lost { silent_ms: u64 },
}

/// Our heartbeat's schedule and the autopilot's liveness.
#[derive(Debug, Clone)]
pub struct Liveness {
    period_ns: u64,
    timeout_ns: u64,
    autopilot_system_id: u8,
    next_heartbeat_ns: Option<u64>,
    last_autopilot_ns: Option<u64>,
    state: AutopilotState,
}

impl Liveness {
    /// `autopilot_system_id` 0 follows any autopilot.
    pub fn new(period_ns: u64, timeout_ns: u64, autopilot_system_id: u8) -> Self {
        Self {
            period_ns,
            timeout_ns,
            autopilot_system_id,
            next_heartbeat_ns: None,
            last_autopilot_ns: None,
            state: AutopilotState::Unknown,
        }
    }

    pub fn state(&self) -> AutopilotState {
        self.state
    }

    /// True when our heartbeat is due at `now_ns` (at once, then once a period, on a fixed
    /// schedule that does not drift, skipping the periods that were missed).
    pub fn heartbeat_due(&mut self, now_ns: u64) -> bool {
        match self.next_heartbeat_ns {
            Some(next) if now_ns < next => false,
            Some(next) => {
                let missed = (now_ns - next) / self.period_ns;
                self.next_heartbeat_ns = Some(next + (missed + 1) * self.period_ns);
                true
            }
            None => {
                self.next_heartbeat_ns = Some(now_ns + self.period_ns);
                true
            }
        }
    }

    /// Nanoseconds from `now_ns` until the next heartbeat is due (0 if due).
    pub fn until_heartbeat_ns(&self, now_ns: u64) -> u64 {
        self.next_heartbeat_ns
            .map_or(0, |next| next.saturating_sub(now_ns))
    }

    /// Takes a heartbeat from `(system_id, component_id)` received at `now_ns`. Only an
    /// autopilot's (not `MAV_AUTOPILOT_INVALID`) of the configured system counts.
    pub fn heartbeat_received(
        &mut self,
        heartbeat: &HEARTBEAT_DATA,
        system_id: u8,
        component_id: u8,
        now_ns: u64,
    ) -> Option<Transition> {
        let ours = self.autopilot_system_id == 0 || self.autopilot_system_id == system_id;
        if !ours || heartbeat.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID {
            return None;
        }
        self.last_autopilot_ns = Some(now_ns);
        match self.state {
            AutopilotState::Seen { .. } => None,
            AutopilotState::Unknown | AutopilotState::Lost => {
                self.state = AutopilotState::Seen { component_id };
                let transition = Transition::Seen {
                    system_id,
                    component_id,
                };
                log(transition);
                Some(transition)
            }
        }
    }

    /// Marks the autopilot lost when it has been silent past the timeout at `now_ns`.
    pub fn check(&mut self, now_ns: u64) -> Option<Transition> {
        let (AutopilotState::Seen { .. }, Some(last)) = (self.state, self.last_autopilot_ns) else {
            return None;
        };
        let silent = now_ns.saturating_sub(last);
        if silent <= self.timeout_ns {
            return None;
        }
        self.state = AutopilotState::Lost;
        let transition = Transition::Lost {
            silent_ms: silent / 1_000_000,
        };
        log(transition);
        Some(transition)
    }
}

fn log(transition: Transition) {
    match transition {
        Transition::Seen {
            system_id,
            component_id,
        } => tracing::info!("mavlink: autopilot {system_id}/{component_id} seen"),
        Transition::Lost { silent_ms } => {
            tracing::warn!("mavlink: autopilot lost (no heartbeat for {silent_ms} ms)")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn px4_heartbeat() -> HEARTBEAT_DATA {
        HEARTBEAT_DATA {
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            ..heartbeat()
        }
    }

    #[test]
    fn our_heartbeat_is_an_onboard_controller_without_autopilot() {
        let h = heartbeat();
        assert_eq!(h.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
        assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
    }

    #[test]
    fn heartbeats_keep_a_fixed_schedule() {
        let mut l = Liveness::new(1000 * MS, 3000 * MS, 1);
        assert!(l.heartbeat_due(10 * MS));
        assert!(!l.heartbeat_due(500 * MS));
        assert_eq!(l.until_heartbeat_ns(500 * MS), 510 * MS);
        assert!(l.heartbeat_due(1015 * MS));
        assert!(!l.heartbeat_due(1900 * MS));
        assert!(l.heartbeat_due(2010 * MS));
        // A stall of several periods sends one, then resumes on the grid.
        assert!(l.heartbeat_due(7500 * MS));
        assert!(!l.heartbeat_due(7900 * MS));
        assert!(l.heartbeat_due(8010 * MS));
    }

    #[test]
    fn the_autopilot_is_seen_then_lost_then_seen_again_each_reported_once() {
        let mut l = Liveness::new(1000 * MS, 3000 * MS, 1);
        assert_eq!(l.state(), AutopilotState::Unknown);
        assert_eq!(l.check(10_000 * MS), None, "never seen is not lost");
        let seen = l.heartbeat_received(&px4_heartbeat(), 1, 1, 10_000 * MS);
        assert_eq!(
            seen,
            Some(Transition::Seen {
                system_id: 1,
                component_id: 1
            })
        );
        assert_eq!(
            l.heartbeat_received(&px4_heartbeat(), 1, 1, 11_000 * MS),
            None
        );
        assert_eq!(
            l.check(14_000 * MS),
            None,
            "3 s is not yet past the timeout"
        );
        assert_eq!(
            l.check(14_001 * MS),
            Some(Transition::Lost { silent_ms: 3001 })
        );
        assert_eq!(l.check(20_000 * MS), None, "lost once");
        assert_eq!(l.state(), AutopilotState::Lost);
        assert!(l
            .heartbeat_received(&px4_heartbeat(), 1, 1, 21_000 * MS)
            .is_some());
        assert_eq!(l.state(), AutopilotState::Seen { component_id: 1 });
    }

    #[test]
    fn other_systems_and_non_autopilots_do_not_count() {
        let mut l = Liveness::new(1000 * MS, 3000 * MS, 1);
        assert_eq!(l.heartbeat_received(&px4_heartbeat(), 2, 1, MS), None);
        assert_eq!(l.heartbeat_received(&heartbeat(), 1, 100, MS), None);
        assert_eq!(l.state(), AutopilotState::Unknown);
        let mut any = Liveness::new(1000 * MS, 3000 * MS, 0);
        assert!(any.heartbeat_received(&px4_heartbeat(), 2, 1, MS).is_some());
    }
}
