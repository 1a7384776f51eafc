//! Virtual time for tests: a host [`Link`] and a [`McuSim`] joined by a byte channel with
//! a delay per direction (a base plus uniform jitter, order kept), stepped 1 ms at a time.

use std::collections::VecDeque;

use aeos_sim::SimRng;

use crate::link::{Link, LinkConfig, LinkEvent};
use crate::mcu_sim::{McuSim, McuSimConfig};

pub const MS: u64 = 1_000_000;

/// One direction of the channel.
struct Pipe {
    base_ns: u64,
    jitter_ns: u64,
    queue: VecDeque<(u64, Vec<u8>)>,
    last_arrival: u64,
}

impl Pipe {
    fn new(base_ns: u64, jitter_ns: u64) -> Self {
        Self {
            base_ns,
            jitter_ns,
            queue: VecDeque::new(),
            last_arrival: 0,
        }
    }

    fn send(&mut self, sent_ns: u64, bytes: &mut Vec<u8>, rng: &mut SimRng) {
        if bytes.is_empty() {
            return;
        }
        let jitter = (rng.uniform() * self.jitter_ns as f64) as u64;
        let arrival = (sent_ns + self.base_ns + jitter).max(self.last_arrival);
        self.last_arrival = arrival;
        self.queue.push_back((arrival, std::mem::take(bytes)));
    }

    fn due(&mut self, now: u64) -> Option<(u64, Vec<u8>)> {
        if self.queue.front().is_some_and(|(t, _)| *t <= now) {
            self.queue.pop_front()
        } else {
            None
        }
    }
}

pub struct Harness {
    pub link: Link,
    pub mcu: McuSim,
    pub now: u64,
    pub events: Vec<LinkEvent>,
    /// Whether the wire carries bytes (false: a cut cable, both directions).
    pub wire_up: bool,
    down: Pipe,
    up: Pipe,
    rng: SimRng,
    buf: Vec<u8>,
}

impl Harness {
    /// Down (host to MCU) 150 µs + U(0, 200 µs), up 200 µs + U(0, 300 µs).
    pub fn new(link: LinkConfig, mcu: McuSimConfig) -> Self {
        let now = 1_000 * MS;
        let mut link = Link::new(link, now);
        link.connected(now);
        Self {
            link,
            mcu: McuSim::new(mcu, now),
            now,
            events: Vec::new(),
            wire_up: true,
            down: Pipe::new(150_000, 200_000),
            up: Pipe::new(200_000, 300_000),
            rng: SimRng::new(77),
            buf: Vec::new(),
        }
    }

    /// Runs for `ms` milliseconds.
    pub fn run_ms(&mut self, ms: u64) {
        for _ in 0..ms {
            self.step();
        }
    }

    pub fn step(&mut self) {
        self.now += MS;
        let now = self.now;
        let Harness {
            link,
            mcu,
            events,
            down,
            up,
            rng,
            buf,
            wire_up,
            ..
        } = self;
        while let Some((t, bytes)) = down.due(now) {
            if *wire_up {
                mcu.receive(&bytes, t, buf);
                up.send(t, buf, rng);
            }
        }
        mcu.step(now, buf);
        if *wire_up {
            up.send(now, buf, rng);
        } else {
            buf.clear();
        }
        while let Some((t, bytes)) = up.due(now) {
            link.receive(&bytes, t, &mut |e| events.push(e));
        }
        link.poll(now, buf, &mut |e| events.push(e));
        if *wire_up {
            down.send(now, buf, rng);
        } else {
            buf.clear();
        }
    }

    pub fn take_events(&mut self) -> Vec<LinkEvent> {
        std::mem::take(&mut self.events)
    }
}
