//! TIMESYNC (#111) both ways: we answer the autopilot's requests (so that PX4 can map our
//! stamps onto its clock), and we measure the autopilot's offset from the answers to ours.
//!
//! A request carries `tc1 = 0` and `ts1 = the requester's time`; the answer mirrors `ts1`
//! and sets `tc1 = the responder's time`, both in ns (mavlink.io, TIMESYNC). From an
//! answer received at our time `t`, `offset = tc1 - (ts1 + t) / 2` (autopilot minus ours),
//! good to half the round trip `t - ts1`.

use mavlink::dialects::common::TIMESYNC_DATA;

/// Weight of a new sample in the smoothed offset (the first one is taken whole).
const SMOOTHING: f64 = 0.1;

/// What a received TIMESYNC asked of us.
#[derive(Debug, Clone, PartialEq)]
pub enum TimesyncEvent {
    /// A request: send this answer back.
    Answer(TIMESYNC_DATA),
    /// An answer to one of our requests, used: the offset sample and its round trip, ns.
    Sample { offset_ns: i64, rtt_ns: u64 },
    /// An answer that is not to us, not to a request we sent, or took too long.
    Ignored,
}

/// Our side of TIMESYNC.
#[derive(Debug, Clone)]
pub struct TimeSync {
    system_id: u8,
    component_id: u8,
    max_rtt_ns: u64,
    /// ts1 of our last request (only the last one's answer is used).
    pending_ts1: Option<i64>,
    offset_ns: Option<f64>,
    samples: u64,
}

impl TimeSync {
    pub fn new(system_id: u8, component_id: u8, max_rtt_ns: u64) -> Self {
        Self {
            system_id,
            component_id,
            max_rtt_ns,
            pending_ts1: None,
            offset_ns: None,
            samples: 0,
        }
    }

    /// A request stamped with our time `now_ns`, to `target_system` (0 = broadcast).
    pub fn request(&mut self, now_ns: u64, target_system: u8) -> TIMESYNC_DATA {
        let ts1 = now_ns as i64;
        self.pending_ts1 = Some(ts1);
        TIMESYNC_DATA {
            tc1: 0,
            ts1,
            target_system,
            target_component: 0,
        }
    }

    /// The answer to `request` from `(sender_system, sender_component)`, stamped with our
    /// time `now_ns`.
    pub fn answer(
        request: &TIMESYNC_DATA,
        sender_system: u8,
        sender_component: u8,
        now_ns: u64,
    ) -> TIMESYNC_DATA {
        TIMESYNC_DATA {
            tc1: now_ns as i64,
            ts1: request.ts1,
            target_system: sender_system,
            target_component: sender_component,
        }
    }

    /// Takes a TIMESYNC from `(sender_system, sender_component)` received at our `now_ns`.
    /// `answer_requests` is false when the link stamps in the autopilot's clock itself.
    pub fn receive(
        &mut self,
        message: &TIMESYNC_DATA,
        sender_system: u8,
        sender_component: u8,
        now_ns: u64,
        answer_requests: bool,
    ) -> TimesyncEvent {
        if message.tc1 == 0 {
            if !answer_requests {
                return TimesyncEvent::Ignored;
            }
            return TimesyncEvent::Answer(Self::answer(
                message,
                sender_system,
                sender_component,
                now_ns,
            ));
        }
        // An answer: to us (0 from a responder that predates the target fields).
        let to_us = (message.target_system == 0 || message.target_system == self.system_id)
            && (message.target_component == 0 || message.target_component == self.component_id);
        if !to_us || self.pending_ts1 != Some(message.ts1) {
            return TimesyncEvent::Ignored;
        }
        let now = now_ns as i64;
        let rtt_ns = now.saturating_sub(message.ts1);
        if rtt_ns < 0 || rtt_ns as u64 > self.max_rtt_ns {
            return TimesyncEvent::Ignored;
        }
        self.pending_ts1 = None;
        let offset = message.tc1 as f64 - (message.ts1 as f64 + now as f64) / 2.0;
        let smoothed = match self.offset_ns {
            None => offset,
            Some(previous) => previous + SMOOTHING * (offset - previous),
        };
        self.offset_ns = Some(smoothed);
        self.samples += 1;
        TimesyncEvent::Sample {
            offset_ns: offset.round() as i64,
            rtt_ns: rtt_ns as u64,
        }
    }

    /// Autopilot clock minus ours, ns, once an answer has been used.
    pub fn offset_ns(&self) -> Option<i64> {
        self.offset_ns.map(|o| o.round() as i64)
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Our `CLOCK_MONOTONIC` time `ours_ns` in the autopilot's clock, if the offset is known.
    pub fn to_autopilot_ns(&self, ours_ns: u64) -> Option<u64> {
        let offset = self.offset_ns()?;
        Some((ours_ns as i64).saturating_add(offset).max(0) as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An autopilot whose clock runs `offset` ahead of ours, answering after `delay` each way.
    fn answer(
        request: &TIMESYNC_DATA,
        sent_at: u64,
        offset: i64,
        delay: u64,
    ) -> (TIMESYNC_DATA, u64) {
        let their_time = (sent_at + delay) as i64 + offset;
        let reply = TIMESYNC_DATA {
            tc1: their_time,
            ts1: request.ts1,
            target_system: 1,
            target_component: 197,
        };
        (reply, sent_at + 2 * delay)
    }

    #[test]
    fn a_symmetric_round_trip_gives_the_offset() {
        let mut sync = TimeSync::new(1, 197, 50_000_000);
        let offset = 7_000_000_123i64;
        let request = sync.request(1_000_000_000, 1);
        let (reply, received) = answer(&request, 1_000_000_000, offset, 2_000_000);
        let event = sync.receive(&reply, 1, 1, received, true);
        assert_eq!(
            event,
            TimesyncEvent::Sample {
                offset_ns: offset,
                rtt_ns: 4_000_000
            }
        );
        assert_eq!(
            sync.to_autopilot_ns(5_000_000_000),
            Some(5_000_000_000 + offset as u64)
        );
    }

    #[test]
    fn a_negative_offset_works_too() {
        let mut sync = TimeSync::new(1, 197, 50_000_000);
        let request = sync.request(9_000_000_000, 1);
        let (reply, received) = answer(&request, 9_000_000_000, -4_000_000_000, 1_000_000);
        sync.receive(&reply, 1, 1, received, true);
        assert_eq!(sync.offset_ns(), Some(-4_000_000_000));
    }

    #[test]
    fn slow_stale_and_foreign_answers_are_not_used() {
        let mut sync = TimeSync::new(1, 197, 10_000_000);
        let request = sync.request(1_000_000_000, 1);
        let (slow, received) = answer(&request, 1_000_000_000, 5, 20_000_000);
        assert_eq!(
            sync.receive(&slow, 1, 1, received, true),
            TimesyncEvent::Ignored
        );
        let (mut foreign, received) = answer(&request, 1_000_000_000, 5, 1_000);
        foreign.target_component = 42;
        assert_eq!(
            sync.receive(&foreign, 1, 1, received, true),
            TimesyncEvent::Ignored
        );
        let (mut stale, received) = answer(&request, 1_000_000_000, 5, 1_000);
        stale.ts1 -= 1;
        assert_eq!(
            sync.receive(&stale, 1, 1, received, true),
            TimesyncEvent::Ignored
        );
        assert_eq!(sync.offset_ns(), None);
        assert_eq!(sync.to_autopilot_ns(1), None);
    }

    #[test]
    fn requests_are_answered_with_our_time_and_their_ids() {
        let mut sync = TimeSync::new(1, 197, 10_000_000);
        let request = TIMESYNC_DATA {
            tc1: 0,
            ts1: 123_456,
            target_system: 0,
            target_component: 0,
        };
        let event = sync.receive(&request, 1, 1, 777, true);
        assert_eq!(
            event,
            TimesyncEvent::Answer(TIMESYNC_DATA {
                tc1: 777,
                ts1: 123_456,
                target_system: 1,
                target_component: 1
            })
        );
        assert_eq!(
            sync.receive(&request, 1, 1, 777, false),
            TimesyncEvent::Ignored
        );
    }

    #[test]
    fn later_samples_are_smoothed() {
        let mut sync = TimeSync::new(1, 197, 50_000_000);
        for (i, offset) in [1_000_000i64, 2_000_000].iter().enumerate() {
            let t = 1_000_000_000 * (i as u64 + 1);
            let request = sync.request(t, 1);
            let (reply, received) = answer(&request, t, *offset, 1_000);
            sync.receive(&reply, 1, 1, received, true);
        }
        assert_eq!(sync.offset_ns(), Some(1_100_000));
        assert_eq!(sync.samples(), 2);
    }
}
