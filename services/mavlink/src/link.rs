//! The link to the autopilot: one MAVLink connection, a receive thread that never blocks
//! the send path, and the state of our side (odometry encoder, heartbeat and liveness,
//! TIMESYNC). No bus here: [`MavlinkLink::send_odometry`] takes an `Odometry` from anywhere.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use aeos_types::{monotonic_ns, Odometry, Stage};
use mavlink::dialects::common::{MavMessage, TIMESYNC_DATA};
use mavlink::{Connectable, ConnectionAddress, MavConnection, MavHeader, MavlinkVersion};

use crate::config::{MavlinkServiceConfig, TimeBase};
use crate::liveness::{heartbeat, AutopilotState, Liveness};
use crate::odometry::OdometryEncoder;
use crate::timesync::{TimeSync, TimesyncEvent};
use crate::MavlinkError;

/// How long the receive thread blocks in one read before it looks at the stop flag.
const RECEIVE_TIMEOUT: Duration = Duration::from_millis(100);

type Connection = mavlink::Connection<MavMessage>;

/// A message from the autopilot side, stamped with our monotonic time on arrival.
struct Received {
    header: MavHeader,
    message: MavMessage,
    at_ns: u64,
}

/// Counters of the link, for the service's status and the tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    pub odometry_sent: u64,
    pub heartbeats_sent: u64,
    pub timesync_requests_sent: u64,
    pub messages_received: u64,
    /// Sends that failed (logged), or that had no peer yet (`udpin` before the autopilot
    /// spoke).
    pub send_failures: u64,
}

/// Our end of the MAVLink link.
pub struct MavlinkLink {
    connection: Arc<Connection>,
    address: String,
    header: MavHeader,
    config: MavlinkServiceConfig,
    encoder: OdometryEncoder,
    liveness: Liveness,
    timesync: TimeSync,
    next_timesync_ns: u64,
    received: Receiver<Received>,
    stop: Arc<AtomicBool>,
    receiver_thread: Option<JoinHandle<()>>,
    counters: LinkCounters,
    time_base_reported: bool,
}

impl MavlinkLink {
    /// Opens `config.address` (validated first) and starts the receive thread.
    pub fn open(config: MavlinkServiceConfig) -> Result<Self, MavlinkError> {
        config.validate()?;
        let address = config.address.clone();
        let connect_error = |source| MavlinkError::Connect {
            address: address.clone(),
            source,
        };
        let parsed = match ConnectionAddress::parse_address(&address).map_err(connect_error)? {
            ConnectionAddress::Udp(udp) => {
                ConnectionAddress::Udp(udp.read_timeout(RECEIVE_TIMEOUT))
            }
            ConnectionAddress::Serial(serial) => {
                ConnectionAddress::Serial(serial.timeout(RECEIVE_TIMEOUT))
            }
            other => other,
        };
        let mut connection: Connection = parsed.connect::<MavMessage>().map_err(connect_error)?;
        // ODOMETRY's reset_counter, estimator_type and quality are MAVLink 2 extensions.
        connection.set_protocol_version(MavlinkVersion::V2);
        connection.set_allow_recv_any_version(true);
        let connection = Arc::new(connection);
        let header = MavHeader {
            system_id: u32::from(config.system_id),
            component_id: config.component_id,
            sequence: 0,
        };
        let (sender, received) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let answer_requests = config.time_base == TimeBase::Companion;
        let receiver_thread = {
            let connection = Arc::clone(&connection);
            let stop = Arc::clone(&stop);
            let address = address.clone();
            std::thread::Builder::new()
                .name("mavlink-rx".into())
                .spawn(move || {
                    receive_loop(
                        &connection,
                        header,
                        answer_requests,
                        &stop,
                        &sender,
                        &address,
                    )
                })
                .map_err(MavlinkError::Thread)?
        };
        // A serial read retries its timeouts inside the crate: that thread cannot be
        // joined at drop and is left to end with the process.
        let joinable = address.starts_with("udp");
        tracing::info!(
            "mavlink: {} as {}/{}, time base {}",
            address,
            config.system_id,
            config.component_id,
            config.time_base.as_str()
        );
        Ok(Self {
            connection,
            address,
            header,
            encoder: OdometryEncoder::new(config.reset_jump_m, config.degenerate_quality_penalty),
            liveness: Liveness::new(
                config.heartbeat_period_ms * 1_000_000,
                config.autopilot_timeout_ms * 1_000_000,
                config.autopilot_system_id,
            ),
            timesync: TimeSync::new(
                config.system_id,
                config.component_id,
                config.timesync_max_rtt_ms * 1_000_000,
            ),
            next_timesync_ns: 0,
            config,
            received,
            stop,
            receiver_thread: if joinable {
                Some(receiver_thread)
            } else {
                None
            },
            counters: LinkCounters::default(),
            time_base_reported: false,
        })
    }

    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    pub fn autopilot(&self) -> AutopilotState {
        self.liveness.state()
    }

    /// Autopilot clock minus ours, ns, once a TIMESYNC answer has been used.
    pub fn autopilot_offset_ns(&self) -> Option<i64> {
        self.timesync.offset_ns()
    }

    /// The reset counter the next ODOMETRY carries (before it sees its message).
    pub fn reset_counter(&self) -> u8 {
        self.encoder.reset_counter()
    }

    /// Handles what arrived, sends a heartbeat and a TIMESYNC request when due, and
    /// notices a silent autopilot. Returns how long until the next heartbeat is due.
    pub fn poll(&mut self) -> Result<Duration, MavlinkError> {
        loop {
            match self.received.try_recv() {
                Ok(received) => self.handle(received),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    tracing::warn!("mavlink: the receive thread has stopped");
                    break;
                }
            }
        }
        let now = monotonic_ns();
        self.liveness.check(now);
        if self.liveness.heartbeat_due(now) {
            self.send("HEARTBEAT", &MavMessage::HEARTBEAT(heartbeat()))?;
            self.counters.heartbeats_sent += 1;
        }
        if self.config.timesync_period_ms > 0 && now >= self.next_timesync_ns {
            self.next_timesync_ns = now + self.config.timesync_period_ms * 1_000_000;
            let request = self
                .timesync
                .request(monotonic_ns(), self.config.autopilot_system_id);
            self.send("TIMESYNC", &MavMessage::TIMESYNC(request))?;
            self.counters.timesync_requests_sent += 1;
        }
        Ok(Duration::from_nanos(
            self.liveness.until_heartbeat_ns(monotonic_ns()),
        ))
    }

    /// Sends one ODOMETRY for `odometry`.
    ///
    /// `time_usec` is the measurement's time in our `CLOCK_MONOTONIC`: the moment its scan
    /// was published by the sensor source (the trace's source stamp; the odometry's pose
    /// is at the scan's end, just before), or now when the trace has no such stamp. With
    /// `time_base = "autopilot"` the measured offset is added once it is known.
    pub fn send_odometry(&mut self, odometry: &Odometry) -> Result<(), MavlinkError> {
        let measured_ns = odometry
            .trace
            .stamp_of(Stage::Source)
            .unwrap_or_else(monotonic_ns);
        let stamp_ns = match self.config.time_base {
            TimeBase::Companion => measured_ns,
            TimeBase::Autopilot => match self.timesync.to_autopilot_ns(measured_ns) {
                Some(theirs) => {
                    if !self.time_base_reported {
                        self.time_base_reported = true;
                        tracing::info!("mavlink: ODOMETRY now stamped in the autopilot's clock");
                    }
                    theirs
                }
                None => measured_ns,
            },
        };
        let message = self.encoder.encode(odometry, stamp_ns / 1000);
        self.send("ODOMETRY", &MavMessage::ODOMETRY(message))?;
        self.counters.odometry_sent += 1;
        Ok(())
    }

    fn handle(&mut self, received: Received) {
        self.counters.messages_received += 1;
        let Ok(system_id) = u8::try_from(received.header.system_id) else {
            return;
        };
        let component_id = received.header.component_id;
        match &received.message {
            MavMessage::HEARTBEAT(h) => {
                self.liveness
                    .heartbeat_received(h, system_id, component_id, received.at_ns);
            }
            MavMessage::TIMESYNC(t) => {
                let from_autopilot = self.config.autopilot_system_id == 0
                    || self.config.autopilot_system_id == system_id;
                if !from_autopilot {
                    return;
                }
                // Requests were answered on the receive thread already.
                let first = self.timesync.offset_ns().is_none();
                if let TimesyncEvent::Sample { offset_ns, rtt_ns } =
                    self.timesync
                        .receive(t, system_id, component_id, received.at_ns, false)
                {
                    if first {
                        tracing::info!(
                            "mavlink: autopilot clock offset {:.3} ms (round trip {:.3} ms)",
                            offset_ns as f64 * 1e-6,
                            rtt_ns as f64 * 1e-6
                        );
                    }
                }
            }
            _ => {}
        }
    }

    fn send(&mut self, name: &'static str, message: &MavMessage) -> Result<(), MavlinkError> {
        match self.connection.send(&self.header, message) {
            Ok(0) => {
                // No peer yet (udpin before the autopilot spoke): nothing to send to.
                self.counters.send_failures += 1;
                Ok(())
            }
            Ok(_) => Ok(()),
            Err(e) => {
                self.counters.send_failures += 1;
                let error = MavlinkError::Send {
                    message: name,
                    address: self.address.clone(),
                    reason: e.to_string(),
                };
                // A datagram that found no listener is not fatal: the autopilot may come
                // up later. Other write errors end the service.
                if let mavlink::error::MessageWriteError::Io(io) = &e {
                    if matches!(
                        io.kind(),
                        std::io::ErrorKind::ConnectionRefused
                            | std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::NetworkUnreachable
                            | std::io::ErrorKind::HostUnreachable
                    ) {
                        tracing::debug!("{error}");
                        return Ok(());
                    }
                }
                Err(error)
            }
        }
    }
}

impl Drop for MavlinkLink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.receiver_thread.take() {
            if thread.join().is_err() {
                tracing::warn!("mavlink: the receive thread panicked");
            }
        }
    }
}

/// Receives until `stop`: answers TIMESYNC requests at once (their round trip is what the
/// autopilot's filter weighs), hands everything else to the link, stamped on arrival.
fn receive_loop(
    connection: &Connection,
    header: MavHeader,
    answer_requests: bool,
    stop: &AtomicBool,
    sender: &mpsc::Sender<Received>,
    address: &str,
) {
    let mut errors_logged = 0u32;
    while !stop.load(Ordering::Relaxed) {
        match connection.recv() {
            Ok((from, message)) => {
                let at_ns = monotonic_ns();
                if let MavMessage::TIMESYNC(t) = &message {
                    if t.tc1 == 0 {
                        if answer_requests {
                            answer(connection, header, &from, t, at_ns, address);
                        }
                        continue;
                    }
                }
                if sender
                    .send(Received {
                        header: from,
                        message,
                        at_ns,
                    })
                    .is_err()
                {
                    return;
                }
            }
            Err(mavlink::error::MessageReadError::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => {
                // Corrupt frames and unknown messages are skipped; a few are logged.
                if errors_logged < 10 {
                    errors_logged += 1;
                    tracing::debug!("mavlink: {address}: receive: {e}");
                }
                if let mavlink::error::MessageReadError::Io(_) = e {
                    std::thread::sleep(RECEIVE_TIMEOUT);
                }
            }
        }
    }
}

fn answer(
    connection: &Connection,
    header: MavHeader,
    from: &MavHeader,
    request: &TIMESYNC_DATA,
    at_ns: u64,
    address: &str,
) {
    let Ok(system_id) = u8::try_from(from.system_id) else {
        return;
    };
    let _ = at_ns;
    let reply = TimeSync::answer(request, system_id, from.component_id, monotonic_ns());
    if let Err(e) = connection.send(&header, &MavMessage::TIMESYNC(reply)) {
        tracing::debug!("mavlink: {address}: cannot answer TIMESYNC: {e}");
    }
}
