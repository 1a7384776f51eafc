//! A [`Link`] pumped over a [`PortSupervisor`]: one [`RotorDriver::step`] opens the port if
//! needed, sends what the link has due, and reads (blocking up to the port's read timeout)
//! and feeds what arrived. A lost port becomes a [`crate::link::Fault::Disconnected`] and is
//! reopened with backoff.

use aeos_types::Clock;

use crate::link::{Link, LinkEvent};
use crate::serial::{OpenOutcome, Port, PortSupervisor, SerialError};

/// Longest sleep of one step while the port is closed, so the caller's loop stays
/// responsive (ns).
const MAX_IDLE_NS: u64 = 20_000_000;

/// The host side of the rotor link over a real port; see the module documentation.
pub struct RotorDriver<F, C> {
    link: Link,
    port: PortSupervisor<F>,
    clock: C,
    rx: [u8; 512],
    tx: Vec<u8>,
}

impl<F, C> RotorDriver<F, C>
where
    F: FnMut() -> Result<Box<dyn Port>, SerialError>,
    C: Clock,
{
    pub fn new(link: Link, port: PortSupervisor<F>, clock: C) -> Self {
        Self {
            link,
            port,
            clock,
            rx: [0; 512],
            tx: Vec::with_capacity(512),
        }
    }

    pub fn link(&self) -> &Link {
        &self.link
    }

    pub fn link_mut(&mut self) -> &mut Link {
        &mut self.link
    }

    pub fn port(&self) -> &PortSupervisor<F> {
        &self.port
    }

    /// Sets the commanded rotor speed (rad/s), stamped now.
    pub fn set_motor_speed(&mut self, angular_velocity: f64) -> bool {
        let now = self.clock.now_ns();
        self.link.set_motor_speed(angular_velocity, now)
    }

    /// Sends what the link has due now (a new command) without waiting to read; false when
    /// the port is closed or nothing was due.
    pub fn send_now(&mut self, on_event: &mut impl FnMut(LinkEvent)) -> bool {
        if !self.port.is_open() {
            return false;
        }
        self.tx.clear();
        let now = self.clock.now_ns();
        self.link.poll(now, &mut self.tx, on_event);
        if self.tx.is_empty() {
            return false;
        }
        match self.port.write_all(&self.tx, now) {
            Ok(()) => true,
            Err(e) => {
                self.lost(e, on_event);
                false
            }
        }
    }

    /// One round: open, send, receive. Never fails: errors of the port become link faults
    /// (and the port is reopened later).
    pub fn step(&mut self, on_event: &mut impl FnMut(LinkEvent)) {
        let now = self.clock.now_ns();
        match self.port.ensure_open(now) {
            OpenOutcome::AlreadyOpen => {}
            OpenOutcome::Opened => self.link.connected(now),
            OpenOutcome::Waiting(wait_ns) => {
                self.tx.clear();
                self.link.poll(now, &mut self.tx, on_event);
                std::thread::sleep(std::time::Duration::from_nanos(
                    wait_ns.clamp(1_000_000, MAX_IDLE_NS),
                ));
                return;
            }
        }
        self.tx.clear();
        let now = self.clock.now_ns();
        self.link.poll(now, &mut self.tx, on_event);
        if !self.tx.is_empty() {
            if let Err(e) = self.port.write_all(&self.tx, now) {
                self.lost(e, on_event);
                return;
            }
        }
        match self.port.read(&mut self.rx, now) {
            Ok(0) => {}
            Ok(n) => {
                let now = self.clock.now_ns();
                self.link.receive(&self.rx[..n], now, on_event);
            }
            Err(e) => self.lost(e, on_event),
        }
    }

    fn lost(&mut self, e: SerialError, on_event: &mut impl FnMut(LinkEvent)) {
        tracing::warn!("rotor: {e}; reopening");
        let now = self.clock.now_ns();
        self.link.disconnected(now, on_event);
    }
}
