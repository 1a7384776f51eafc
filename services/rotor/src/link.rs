//! The host side of the link, independent of the transport: feed it the bytes received and
//! the host's monotonic time; it yields [`LinkEvent`]s (encoder and IMU samples in host time,
//! MCU heartbeats, faults) and produces the bytes to send (motor commands, sync requests,
//! heartbeats). It tracks staleness and counts every kind of error; each fault kind is
//! logged once (with its numbers) the first time it happens, later ones at debug level.

use crate::clock_sync::{ClockSync, ClockSyncConfig, SyncOutcome, SyncSample};
use crate::frame::{encode_frame, FrameDecoder, FrameError, MAX_WIRE};
use crate::messages::{
    self, status, Down, HostHeartbeat, McuHeartbeat, MessageError, MotorSpeed, SyncRequest, Up,
    MAX_MESSAGE_LEN,
};

/// Settings of a [`Link`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkConfig {
    /// No valid frame for this long: the link is stale (ns).
    pub stale_after_ns: u64,
    /// Period of `SyncRequest`s (ns).
    pub sync_period_ns: u64,
    /// Period of host `Heartbeat`s (ns).
    pub heartbeat_period_ns: u64,
    /// The last motor command is sent again at this period (ns) ...
    pub command_resend_ns: u64,
    /// ... for this long after it was set; then the host falls silent and the MCU's
    /// watchdog takes over (ns). A dead controller is not masked by the resending.
    pub command_hold_ns: u64,
    /// Encoder resolution the MCU must report; 0 accepts any.
    pub expected_ticks_per_rev: u32,
    /// An MCU time going back by more than this is a reboot (µs).
    pub reboot_after_us: u64,
    pub clock: ClockSyncConfig,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            stale_after_ns: 300_000_000,
            sync_period_ns: 200_000_000,
            heartbeat_period_ns: 100_000_000,
            command_resend_ns: 50_000_000,
            command_hold_ns: 300_000_000,
            expected_ticks_per_rev: 0,
            reboot_after_us: 100_000,
            clock: ClockSyncConfig::default(),
        }
    }
}

/// One encoder reading in host time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderSample {
    /// Host monotonic time of the reading (ns).
    pub host_time_ns: u64,
    pub mcu_time_us: u64,
    pub ticks: u32,
    pub ticks_per_rev: u32,
    /// The MCU's speed estimate (rad/s).
    pub speed_rad_s: f64,
}

impl EncoderSample {
    /// The angle in `[0, 2π)`.
    pub fn angle(&self) -> f64 {
        if self.ticks_per_rev == 0 {
            return 0.0;
        }
        f64::from(self.ticks % self.ticks_per_rev) / f64::from(self.ticks_per_rev)
            * std::f64::consts::TAU
    }
}

/// One IMU sample in host time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    pub host_time_ns: u64,
    pub mcu_time_us: u64,
    /// m/s².
    pub accel: [f32; 3],
    /// rad/s.
    pub gyro: [f32; 3],
}

/// Something wrong with the link or the MCU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// No valid frame for `silent_ns`.
    Stale {
        silent_ns: u64,
    },
    /// The transport was lost (port closed or gone).
    Disconnected,
    Frame(FrameError),
    UnknownVersion {
        version: u8,
    },
    UnknownType {
        kind: u8,
    },
    BadLength {
        kind: u8,
        expected: usize,
        got: usize,
    },
    /// Frames from the MCU were lost: `got` came where `expected` was due.
    SequenceGap {
        expected: u16,
        got: u16,
        lost: u16,
    },
    /// The MCU's time went back: it rebooted.
    McuReboot {
        from_us: u64,
        to_us: u64,
    },
    /// The MCU's heartbeat says its watchdog holds the motor at the safe speed.
    McuWatchdog,
    McuMotorFault,
    McuEncoderFault,
    /// The MCU dropped frames from the host (its counters rose to these).
    McuRxErrors {
        crc_errors: u32,
        dropped: u32,
    },
    /// The MCU rejected a command (not finite) or clamped it to its limit.
    McuCommandRejected,
    McuSpeedClamped,
    /// The encoder reports another resolution than configured.
    TicksPerRev {
        expected: u32,
        got: u32,
    },
    /// The clock filter restarted after a jump of the MCU's time base.
    ClockJump {
        jump_ns: i64,
    },
}

impl Fault {
    /// A small number per kind, for logging each kind once.
    fn kind_index(&self) -> u32 {
        match self {
            Fault::Stale { .. } => 0,
            Fault::Disconnected => 1,
            Fault::Frame(FrameError::Crc { .. }) => 2,
            Fault::Frame(FrameError::Cut { .. } | FrameError::Truncated { .. }) => 3,
            Fault::Frame(FrameError::Oversize { .. }) => 4,
            Fault::Frame(FrameError::Runt { .. }) => 5,
            Fault::UnknownVersion { .. } => 6,
            Fault::UnknownType { .. } => 7,
            Fault::BadLength { .. } => 8,
            Fault::SequenceGap { .. } => 9,
            Fault::McuReboot { .. } => 10,
            Fault::McuWatchdog => 11,
            Fault::McuMotorFault => 12,
            Fault::McuEncoderFault => 13,
            Fault::McuRxErrors { .. } => 14,
            Fault::McuCommandRejected => 15,
            Fault::McuSpeedClamped => 16,
            Fault::TicksPerRev { .. } => 17,
            Fault::ClockJump { .. } => 18,
        }
    }
}

/// What the link reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkEvent {
    Encoder(EncoderSample),
    Imu(ImuSample),
    Heartbeat(McuHeartbeat),
    Fault(Fault),
    /// Valid frames arrive again after the link was stale.
    Recovered {
        silent_ns: u64,
    },
}

/// Counters of a [`Link`] (the frame decoder's are merged in).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    pub bytes_rx: u64,
    pub bytes_tx: u64,
    pub frames_rx: u64,
    pub frames_tx: u64,
    pub crc_errors: u64,
    pub cut_frames: u64,
    pub oversize: u64,
    pub runts: u64,
    pub resync_bytes: u64,
    pub unknown_version: u64,
    pub unknown_type: u64,
    pub bad_length: u64,
    /// Gaps in the MCU's sequence numbers, and the frames they lost.
    pub sequence_gaps: u64,
    pub frames_lost: u64,
    pub encoder_samples: u64,
    pub imu_samples: u64,
    /// Samples dropped because the clock was not synced yet.
    pub unsynced_samples: u64,
    /// Samples whose host time was raised to keep the stream strictly increasing.
    pub time_clamped: u64,
    pub sync_accepted: u64,
    pub sync_rejected: u64,
    /// Replies that echo no request this link sent recently.
    pub sync_unmatched: u64,
    pub stale_events: u64,
    pub disconnects: u64,
    pub mcu_reboots: u64,
    pub commands_sent: u64,
    pub ticks_mismatch: u64,
}

impl LinkCounters {
    /// Frames lost or damaged in any way on the way in.
    pub fn input_errors(&self) -> u64 {
        self.crc_errors
            + self.cut_frames
            + self.oversize
            + self.runts
            + self.unknown_version
            + self.unknown_type
            + self.bad_length
    }
}

#[derive(Debug, Clone, Copy)]
struct Command {
    speed: f32,
    set_ns: u64,
    /// When it was last sent, if since it was set.
    sent_ns: Option<u64>,
}

/// Sync requests in flight are matched by their echoed time.
const PENDING_SYNC: usize = 4;

/// The host side of the link; see the module documentation.
#[derive(Debug, Clone)]
pub struct Link {
    config: LinkConfig,
    decoder: FrameDecoder,
    clock: ClockSync,
    counters: LinkCounters,
    tx_seq: u16,
    rx_seq: Option<u16>,
    connected: bool,
    /// A 0x00 is owed to the MCU (a new connection): it ends any frame it has half.
    flush_owed: bool,
    last_rx_ns: u64,
    stale: bool,
    next_sync_ns: u64,
    next_heartbeat_ns: u64,
    pending_sync: [u64; PENDING_SYNC],
    pending_next: usize,
    command: Option<Command>,
    last_status: u32,
    last_mcu_rx_errors: (u32, u32),
    last_mcu_time_us: Option<u64>,
    last_encoder_ns: u64,
    last_imu_ns: u64,
    last_heartbeat: Option<McuHeartbeat>,
    reported: u32,
}

impl Link {
    /// A link created at `now_ns`, not yet connected (see [`Link::connected`]); it goes
    /// stale if no frame arrives within `stale_after_ns` of now.
    pub fn new(config: LinkConfig, now_ns: u64) -> Self {
        Self {
            config,
            decoder: FrameDecoder::new(),
            clock: ClockSync::new(config.clock),
            counters: LinkCounters::default(),
            tx_seq: 0,
            rx_seq: None,
            connected: false,
            flush_owed: false,
            last_rx_ns: now_ns,
            stale: false,
            next_sync_ns: now_ns,
            next_heartbeat_ns: now_ns,
            pending_sync: [u64::MAX; PENDING_SYNC],
            pending_next: 0,
            command: None,
            last_status: 0,
            last_mcu_rx_errors: (0, 0),
            last_mcu_time_us: None,
            last_encoder_ns: 0,
            last_imu_ns: 0,
            last_heartbeat: None,
            reported: 0,
        }
    }

    pub fn config(&self) -> &LinkConfig {
        &self.config
    }

    pub fn counters(&self) -> LinkCounters {
        let f = self.decoder.counters();
        LinkCounters {
            crc_errors: f.crc_errors,
            cut_frames: f.cut_frames,
            oversize: f.oversize,
            runts: f.runts,
            resync_bytes: f.resync_bytes,
            ..self.counters
        }
    }

    pub fn clock(&self) -> &ClockSync {
        &self.clock
    }

    pub fn is_stale(&self) -> bool {
        self.stale
    }

    pub fn is_connected(&self) -> bool {
        self.connected
    }

    /// The MCU's last heartbeat.
    pub fn last_heartbeat(&self) -> Option<&McuHeartbeat> {
        self.last_heartbeat.as_ref()
    }

    /// The transport was opened: the next transmission starts with a 0x00, syncs at once
    /// and repeats the motor command (if still held).
    pub fn connected(&mut self, now_ns: u64) {
        self.connected = true;
        self.flush_owed = true;
        self.next_sync_ns = now_ns;
        self.next_heartbeat_ns = now_ns;
        if let Some(c) = &mut self.command {
            c.sent_ns = None;
        }
        tracing::info!("rotor link: transport open");
    }

    /// The transport was lost: a half-received frame is dropped (counted as cut), the
    /// sequence check restarts, and a [`Fault::Disconnected`] is reported.
    pub fn disconnected(&mut self, now_ns: u64, on_event: &mut impl FnMut(LinkEvent)) {
        if !self.connected {
            return;
        }
        self.connected = false;
        self.counters.disconnects += 1;
        if let Some(e) = self.decoder.reset() {
            self.fault(Fault::Frame(e), on_event);
        }
        self.rx_seq = None;
        self.pending_sync = [u64::MAX; PENDING_SYNC];
        tracing::debug!(now_ns, "rotor link: transport lost");
        self.fault(Fault::Disconnected, on_event);
    }

    /// Sets the commanded rotor speed (rad/s); it goes out on the next [`Link::poll`]. A
    /// non-finite speed is refused (returns false).
    pub fn set_motor_speed(&mut self, angular_velocity: f64, now_ns: u64) -> bool {
        if !angular_velocity.is_finite() {
            tracing::warn!(
                angular_velocity,
                "rotor link: non-finite motor command refused"
            );
            return false;
        }
        let speed = angular_velocity.clamp(f64::from(f32::MIN), f64::from(f32::MAX)) as f32;
        self.command = Some(Command {
            speed,
            set_ns: now_ns,
            sent_ns: None,
        });
        true
    }

    /// Checks staleness and appends what is due to `out`: the flush byte after a connect,
    /// a new or repeated motor command, a sync request, a heartbeat. Write `out` right away:
    /// sync requests carry `now_ns` as their send time.
    pub fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>, on_event: &mut impl FnMut(LinkEvent)) {
        let silent = now_ns.saturating_sub(self.last_rx_ns);
        if !self.stale && silent > self.config.stale_after_ns {
            self.stale = true;
            self.counters.stale_events += 1;
            self.fault(Fault::Stale { silent_ns: silent }, on_event);
        }
        if !self.connected {
            return;
        }
        if self.flush_owed {
            out.push(0);
            self.counters.bytes_tx += 1;
            self.flush_owed = false;
        }
        if let Some(c) = self.command {
            let held = now_ns.saturating_sub(c.set_ns) <= self.config.command_hold_ns;
            let due = match c.sent_ns {
                None => true,
                Some(t) => held && now_ns.saturating_sub(t) >= self.config.command_resend_ns,
            };
            if due {
                self.send(
                    &Down::MotorSpeed(MotorSpeed {
                        host_time_ns: now_ns,
                        angular_velocity_rad_s: c.speed,
                    }),
                    out,
                );
                self.counters.commands_sent += 1;
                self.command = Some(Command {
                    sent_ns: Some(now_ns),
                    ..c
                });
            }
        }
        if now_ns >= self.next_sync_ns {
            self.send(
                &Down::SyncRequest(SyncRequest {
                    host_time_ns: now_ns,
                }),
                out,
            );
            self.pending_sync[self.pending_next] = now_ns;
            self.pending_next = (self.pending_next + 1) % PENDING_SYNC;
            self.next_sync_ns = now_ns + self.config.sync_period_ns.max(1);
        }
        if now_ns >= self.next_heartbeat_ns {
            let crc = self.decoder.counters().crc_errors + self.decoder.counters().cut_frames;
            self.send(
                &Down::Heartbeat(HostHeartbeat {
                    host_time_ns: now_ns,
                    rx_crc_errors: u32::try_from(crc).unwrap_or(u32::MAX),
                }),
                out,
            );
            self.next_heartbeat_ns = now_ns + self.config.heartbeat_period_ns.max(1);
        }
    }

    fn send(&mut self, message: &Down, out: &mut Vec<u8>) {
        let mut payload = [0u8; MAX_MESSAGE_LEN];
        let mut wire = [0u8; MAX_WIRE];
        // Both buffers are sized for the largest message, so neither step can fail.
        let written = message
            .encode(self.tx_seq, &mut payload)
            .ok()
            .and_then(|n| encode_frame(&payload[..n], &mut wire).ok());
        match written {
            Some(n) => {
                out.extend_from_slice(&wire[..n]);
                self.tx_seq = self.tx_seq.wrapping_add(1);
                self.counters.frames_tx += 1;
                self.counters.bytes_tx += n as u64;
            }
            None => tracing::error!(?message, "rotor link: cannot encode a message"),
        }
    }

    /// Feeds bytes received at `now_ns`.
    pub fn receive(&mut self, bytes: &[u8], now_ns: u64, on_event: &mut impl FnMut(LinkEvent)) {
        self.counters.bytes_rx += bytes.len() as u64;
        // The decoder lends each payload only inside its callback, which cannot borrow the
        // rest of `self`; payloads are copied out one by one (at most 64 bytes).
        let mut decoder = std::mem::take(&mut self.decoder);
        decoder.push(bytes, |result| match result {
            Ok(payload) => self.payload(payload, now_ns, on_event),
            Err(e) => self.fault(Fault::Frame(e), on_event),
        });
        self.decoder = decoder;
    }

    fn payload(&mut self, payload: &[u8], now_ns: u64, on_event: &mut impl FnMut(LinkEvent)) {
        let (header, message) = match Up::decode(payload) {
            Ok(x) => x,
            Err(e) => {
                let fault = match e {
                    MessageError::Short { len } => Fault::BadLength {
                        kind: 0,
                        expected: messages::HEADER_LEN,
                        got: len,
                    },
                    MessageError::UnknownVersion { version } => {
                        self.counters.unknown_version += 1;
                        Fault::UnknownVersion { version }
                    }
                    MessageError::UnknownType { kind, seq } => {
                        self.counters.unknown_type += 1;
                        self.check_seq(seq, on_event);
                        self.alive(now_ns, on_event);
                        Fault::UnknownType { kind }
                    }
                    MessageError::BadLength {
                        kind,
                        seq,
                        expected,
                        got,
                    } => {
                        self.check_seq(seq, on_event);
                        Fault::BadLength {
                            kind,
                            expected,
                            got,
                        }
                    }
                    MessageError::BufferTooSmall { .. } => return,
                };
                if matches!(fault, Fault::BadLength { .. }) {
                    self.counters.bad_length += 1;
                }
                self.fault(fault, on_event);
                return;
            }
        };
        self.counters.frames_rx += 1;
        self.check_seq(header.seq, on_event);
        self.alive(now_ns, on_event);
        match message {
            Up::Encoder(m) => {
                self.mcu_time(m.mcu_time_us, on_event);
                let expected = self.config.expected_ticks_per_rev;
                if expected != 0 && m.ticks_per_rev != expected {
                    self.counters.ticks_mismatch += 1;
                    self.fault(
                        Fault::TicksPerRev {
                            expected,
                            got: m.ticks_per_rev,
                        },
                        on_event,
                    );
                }
                if let Some(t) = self.host_time(m.mcu_time_us, Stream::Encoder) {
                    self.counters.encoder_samples += 1;
                    on_event(LinkEvent::Encoder(EncoderSample {
                        host_time_ns: t,
                        mcu_time_us: m.mcu_time_us,
                        ticks: m.ticks,
                        ticks_per_rev: m.ticks_per_rev,
                        speed_rad_s: f64::from(m.speed_mrad_s) * 1e-3,
                    }));
                }
            }
            Up::Imu(m) => {
                self.mcu_time(m.mcu_time_us, on_event);
                if let Some(t) = self.host_time(m.mcu_time_us, Stream::Imu) {
                    self.counters.imu_samples += 1;
                    on_event(LinkEvent::Imu(ImuSample {
                        host_time_ns: t,
                        mcu_time_us: m.mcu_time_us,
                        accel: m.accel,
                        gyro: m.gyro,
                    }));
                }
            }
            Up::Heartbeat(m) => {
                self.mcu_time(m.mcu_time_us, on_event);
                self.heartbeat(&m, on_event);
                on_event(LinkEvent::Heartbeat(m));
            }
            Up::SyncReply(m) => {
                let Some(slot) = self.pending_sync.iter().position(|&t| t == m.host_time_ns) else {
                    self.counters.sync_unmatched += 1;
                    return;
                };
                self.pending_sync[slot] = u64::MAX;
                let sample = SyncSample {
                    t1_host_ns: m.host_time_ns,
                    t2_mcu_us: m.mcu_rx_time_us,
                    t3_mcu_us: m.mcu_tx_time_us,
                    t4_host_ns: now_ns,
                };
                tracing::trace!(?sample, "sync sample");
                match self.clock.add(sample) {
                    SyncOutcome::Accepted => self.counters.sync_accepted += 1,
                    SyncOutcome::Reset { jump_ns } => {
                        self.counters.sync_accepted += 1;
                        self.last_encoder_ns = 0;
                        self.last_imu_ns = 0;
                        self.fault(Fault::ClockJump { jump_ns }, on_event);
                    }
                    SyncOutcome::RejectedInvalid | SyncOutcome::RejectedRtt { .. } => {
                        self.counters.sync_rejected += 1;
                    }
                }
            }
        }
    }

    /// A valid frame arrived: not stale any more.
    fn alive(&mut self, now_ns: u64, on_event: &mut impl FnMut(LinkEvent)) {
        if self.stale {
            self.stale = false;
            let silent_ns = now_ns.saturating_sub(self.last_rx_ns);
            tracing::info!(
                silent_ms = silent_ns / 1_000_000,
                "rotor link: frames arrive again"
            );
            on_event(LinkEvent::Recovered { silent_ns });
        }
        self.last_rx_ns = now_ns;
    }

    fn check_seq(&mut self, seq: u16, on_event: &mut impl FnMut(LinkEvent)) {
        if let Some(last) = self.rx_seq {
            let expected = last.wrapping_add(1);
            let lost = seq.wrapping_sub(expected);
            if lost != 0 && lost < 0x8000 {
                self.counters.sequence_gaps += 1;
                self.counters.frames_lost += u64::from(lost);
                self.fault(
                    Fault::SequenceGap {
                        expected,
                        got: seq,
                        lost,
                    },
                    on_event,
                );
            }
        }
        self.rx_seq = Some(seq);
    }

    /// Watches the MCU's time base for a reboot.
    fn mcu_time(&mut self, mcu_us: u64, on_event: &mut impl FnMut(LinkEvent)) {
        if let Some(last) = self.last_mcu_time_us {
            if mcu_us + self.config.reboot_after_us < last {
                self.counters.mcu_reboots += 1;
                self.clock.reset();
                self.last_encoder_ns = 0;
                self.last_imu_ns = 0;
                self.last_mcu_rx_errors = (0, 0);
                self.next_sync_ns = 0;
                self.fault(
                    Fault::McuReboot {
                        from_us: last,
                        to_us: mcu_us,
                    },
                    on_event,
                );
            }
        }
        self.last_mcu_time_us = Some(mcu_us);
    }

    /// Host time of an MCU sample, strictly increasing per stream; `None` before sync.
    fn host_time(&mut self, mcu_us: u64, stream: Stream) -> Option<u64> {
        let Some(t) = self.clock.to_host_ns(mcu_us) else {
            self.counters.unsynced_samples += 1;
            return None;
        };
        let last = match stream {
            Stream::Encoder => &mut self.last_encoder_ns,
            Stream::Imu => &mut self.last_imu_ns,
        };
        let t = if t <= *last {
            self.counters.time_clamped += 1;
            *last + 1
        } else {
            t
        };
        *last = t;
        Some(t)
    }

    fn heartbeat(&mut self, m: &McuHeartbeat, on_event: &mut impl FnMut(LinkEvent)) {
        let rising = m.status & !self.last_status;
        for (bit, fault) in [
            (status::WATCHDOG_TRIPPED, Fault::McuWatchdog),
            (status::MOTOR_FAULT, Fault::McuMotorFault),
            (status::ENCODER_FAULT, Fault::McuEncoderFault),
            (status::COMMAND_REJECTED, Fault::McuCommandRejected),
            (status::SPEED_CLAMPED, Fault::McuSpeedClamped),
        ] {
            if rising & bit != 0 {
                self.fault(fault, on_event);
            }
        }
        let cleared = self.last_status & !m.status;
        if cleared & status::WATCHDOG_TRIPPED != 0 {
            tracing::info!("rotor link: MCU watchdog cleared, commands are in effect");
        }
        self.last_status = m.status;
        let errors = (m.rx_crc_errors, m.rx_dropped);
        if errors.0 > self.last_mcu_rx_errors.0 || errors.1 > self.last_mcu_rx_errors.1 {
            self.fault(
                Fault::McuRxErrors {
                    crc_errors: errors.0,
                    dropped: errors.1,
                },
                on_event,
            );
        }
        self.last_mcu_rx_errors = errors;
        self.last_heartbeat = Some(*m);
    }

    /// Reports a fault: as an event always, in the log once per kind (then at debug).
    fn fault(&mut self, fault: Fault, on_event: &mut impl FnMut(LinkEvent)) {
        let bit = 1u32 << fault.kind_index();
        let c = self.counters();
        if self.reported & bit == 0 {
            self.reported |= bit;
            tracing::warn!(
                ?fault,
                crc_errors = c.crc_errors,
                cut_frames = c.cut_frames,
                oversize = c.oversize,
                sequence_gaps = c.sequence_gaps,
                frames_lost = c.frames_lost,
                unknown_type = c.unknown_type,
                unknown_version = c.unknown_version,
                bad_length = c.bad_length,
                disconnects = c.disconnects,
                stale_events = c.stale_events,
                "rotor link fault (first of its kind; later ones are counted)"
            );
        } else {
            tracing::debug!(?fault, "rotor link fault");
        }
        on_event(LinkEvent::Fault(fault));
    }
}

#[derive(Debug, Clone, Copy)]
enum Stream {
    Encoder,
    Imu,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcu_sim::{McuSim, McuSimConfig};
    use crate::test_harness::{Harness, MS};
    use std::f64::consts::TAU;

    fn encoders(events: &[LinkEvent]) -> Vec<EncoderSample> {
        events
            .iter()
            .filter_map(|e| match e {
                LinkEvent::Encoder(s) => Some(*s),
                _ => None,
            })
            .collect()
    }

    /// Speed over the samples within `window_ns` before the last one, from the unwrapped
    /// angle and host times.
    fn speed_from_samples(samples: &[EncoderSample], window_ns: u64) -> f64 {
        let last = samples.last().unwrap();
        let first = samples
            .iter()
            .find(|s| s.host_time_ns + window_ns >= last.host_time_ns)
            .unwrap();
        let mut unwrapped = 0.0;
        let mut prev = first.angle();
        for s in samples
            .iter()
            .filter(|s| s.host_time_ns > first.host_time_ns)
        {
            let mut d = s.angle() - prev;
            d -= TAU * (d / TAU).round();
            unwrapped += d;
            prev = s.angle();
        }
        unwrapped / ((last.host_time_ns - first.host_time_ns) as f64 * 1e-9)
    }

    #[test]
    fn closed_loop_in_virtual_time_reaches_the_commanded_speed() {
        let mut h = Harness::new(LinkConfig::default(), McuSimConfig::default());
        h.link.set_motor_speed(4.0, h.now);
        let t0 = h.now;
        // The controller commands at 10 Hz.
        for _ in 0..60 {
            h.link.set_motor_speed(4.0, h.now);
            h.run_ms(100);
        }
        let events = h.take_events();
        assert!(
            !events.iter().any(|e| matches!(
                e,
                LinkEvent::Fault(f) if !matches!(f, Fault::McuWatchdog)
            )),
            "{:?}",
            events
                .iter()
                .filter(|e| matches!(e, LinkEvent::Fault(_)))
                .collect::<Vec<_>>()
        );
        let samples = encoders(&events);
        // 500 Hz for 6 s, less the first ms before the first sync reply.
        assert!(samples.len() > 2_990, "{} samples", samples.len());
        let v = speed_from_samples(&samples, 500 * MS);
        assert!((v - 4.0).abs() < 0.02, "speed {v}");
        // The ramp: 20 ms delay, then 40 rad/s² → 4 rad/s after 120 ms; between samples
        // 100 ms apart the speed never changes faster than the limit allows.
        let early: Vec<_> = samples
            .iter()
            .filter(|s| s.host_time_ns < t0 + 400 * MS)
            .copied()
            .collect();
        assert!(early.first().unwrap().speed_rad_s.abs() < 1e-9);
        let reached = samples
            .iter()
            .find(|s| (s.speed_rad_s - 4.0).abs() < 1e-3)
            .unwrap();
        let ramp_ms = (reached.host_time_ns - t0) as f64 / 1e6;
        assert!(
            (119.0..=125.0).contains(&ramp_ms),
            "4 rad/s after {ramp_ms} ms"
        );
        // Every sample's host time is the true time of its reading, within the bound.
        let clock = h.mcu.config().clock;
        let mut worst = 0i64;
        // Once the window spans the 3 s a skew estimate needs (and a little more).
        for s in samples.iter().filter(|s| s.host_time_ns > t0 + 4_000 * MS) {
            let truth = clock.true_ns(s.mcu_time_us) as i64;
            worst = worst.max((s.host_time_ns as i64 - truth).abs());
        }
        eprintln!(
            "virtual closed loop: speed {v:.4} rad/s, worst sample time error {:.1} us, skew {:.1} ppm",
            worst as f64 / 1e3,
            h.link.clock().skew_ppm().unwrap()
        );
        assert!(worst < 75_000, "worst sample time error {worst} ns");
        let c = h.link.counters();
        assert_eq!(c.input_errors(), 0, "{c:?}");
        assert_eq!(c.sequence_gaps, 0);
        assert_eq!(h.mcu.counters().watchdog_trips, 0);
        assert!(!h.mcu.watchdog_tripped());
    }

    #[test]
    fn link_goes_stale_when_the_mcu_falls_silent_and_recovers() {
        let mut h = Harness::new(LinkConfig::default(), McuSimConfig::default());
        h.run_ms(500);
        assert!(!h.link.is_stale());
        h.take_events();
        h.mcu.faults_mut().mute = true;
        h.run_ms(299);
        assert!(!h.link.is_stale(), "stale before 300 ms of silence");
        h.run_ms(10);
        assert!(h.link.is_stale());
        h.run_ms(1_000);
        let events = h.take_events();
        let stale: Vec<_> = events
            .iter()
            .filter(|e| matches!(e, LinkEvent::Fault(Fault::Stale { .. })))
            .collect();
        assert_eq!(stale.len(), 1, "one stale report per episode");
        assert!(encoders(&events).len() <= 1);
        h.mcu.faults_mut().mute = false;
        h.run_ms(100);
        let events = h.take_events();
        assert!(!h.link.is_stale());
        let recovered = events.iter().find_map(|e| match e {
            LinkEvent::Recovered { silent_ns } => Some(*silent_ns),
            _ => None,
        });
        let silent = recovered.expect("a recovery event");
        assert!((1_300 * MS..1_320 * MS).contains(&silent), "{silent}");
        assert!(encoders(&events).len() > 45);
        // The MCU sequence numbers continued while it was muted: the gap is reported.
        assert_eq!(h.link.counters().stale_events, 1);
        assert!(h.link.counters().frames_lost > 600);
    }

    #[test]
    fn corrupted_and_dropped_bytes_are_counted_and_the_stream_survives() {
        let mut h = Harness::new(LinkConfig::default(), McuSimConfig::default());
        h.mcu.faults_mut().tx_corrupt_probability = 2e-3;
        h.mcu.faults_mut().tx_drop_probability = 2e-3;
        h.mcu.faults_mut().rx_corrupt_probability = 5e-3;
        for _ in 0..50 {
            h.link.set_motor_speed(-3.0, h.now);
            h.run_ms(100);
        }
        let events = h.take_events();
        let c = h.link.counters();
        eprintln!("{c:?}\n{:?}", h.mcu.counters());
        assert!(c.crc_errors > 0 && c.cut_frames > 0, "{c:?}");
        assert!(c.sequence_gaps > 0 && c.frames_lost >= c.sequence_gaps);
        let n = encoders(&events).len();
        assert!(n > 2_200 && n < 2_500, "{n} of 2500 samples");
        // Bad frames never become samples: every sample's time and angle are consistent.
        let clock = h.mcu.config().clock;
        for s in encoders(&events) {
            let true_ns = clock.true_ns(s.mcu_time_us);
            let want = h.mcu.motor().angle_at(true_ns).rem_euclid(TAU);
            let mut d = (s.angle() - want).abs();
            d = d.min(TAU - d);
            assert!(d < 2e-3, "sample at {true_ns}: {} vs {want}", s.angle());
            assert!((s.host_time_ns as i64 - true_ns as i64).abs() < 1_000_000);
        }
        // The MCU saw broken frames from the host and said so.
        assert!(h.mcu.counters().rx_crc_errors > 0);
        assert!(events
            .iter()
            .any(|e| matches!(e, LinkEvent::Fault(Fault::McuRxErrors { .. }))));
        assert!((h.mcu.motor().speed() + 3.0).abs() < 1e-9);
    }

    #[test]
    fn host_stops_repeating_a_dead_controllers_command_and_the_mcu_watchdog_takes_over() {
        let mut h = Harness::new(LinkConfig::default(), McuSimConfig::default());
        h.link.set_motor_speed(5.0, h.now);
        h.run_ms(250);
        assert!(!h.mcu.watchdog_tripped());
        // No new command: resent until 300 ms after it was set, then the MCU waits its
        // 200 ms watchdog and goes to the safe speed.
        h.run_ms(200);
        assert!(!h.mcu.watchdog_tripped(), "tripped before hold + watchdog");
        h.run_ms(100);
        assert!(h.mcu.watchdog_tripped());
        h.run_ms(400);
        assert_eq!(h.mcu.motor().speed(), 0.0);
        let events = h.take_events();
        assert!(events
            .iter()
            .any(|e| matches!(e, LinkEvent::Fault(Fault::McuWatchdog))));
        // A new command clears it.
        h.link.set_motor_speed(2.0, h.now);
        h.run_ms(200);
        assert!(!h.mcu.watchdog_tripped());
        assert!((h.mcu.motor().speed() - 2.0).abs() < 1e-9);
        assert!(h.link.last_heartbeat().unwrap().status & status::WATCHDOG_TRIPPED == 0);
    }

    #[test]
    fn unknown_version_type_and_bad_length_are_counted_and_skipped() {
        let mut link = Link::new(LinkConfig::default(), 0);
        link.connected(0);
        let mut events = Vec::new();
        let mut on = |e| events.push(e);
        let mut wire = vec![0u8];
        let mut push = |payload: &[u8]| {
            let mut buf = [0u8; MAX_WIRE];
            let n = encode_frame(payload, &mut buf).unwrap();
            wire.extend_from_slice(&buf[..n]);
        };
        let mut p = [0u8; 64];
        let hb = Up::Heartbeat(McuHeartbeat {
            mcu_time_us: 10,
            status: 0,
            last_command_seq: 0,
            rx_crc_errors: 0,
            rx_dropped: 0,
        });
        let n = hb.encode(0, &mut p).unwrap();
        push(&p[..n]);
        let mut v2 = p;
        v2[0] = 2;
        v2[2] = 1;
        push(&v2[..n]);
        let mut unknown = p;
        unknown[1] = 0x42;
        unknown[2] = 2;
        push(&unknown[..n]);
        let mut long = p;
        long[2] = 3;
        push(&long[..n + 2]);
        let n = hb.encode(4, &mut p).unwrap();
        push(&p[..n]);
        link.receive(&wire, 1_000, &mut on);
        let c = link.counters();
        assert_eq!(c.unknown_version, 1);
        assert_eq!(c.unknown_type, 1);
        assert_eq!(c.bad_length, 1);
        assert_eq!(c.frames_rx, 2);
        // Frames of an unknown type or length still count in the sequence; the one of an
        // unknown version does not (its header may mean something else), so a gap of 1.
        assert_eq!(c.sequence_gaps, 1);
        let heartbeats = events
            .iter()
            .filter(|e| matches!(e, LinkEvent::Heartbeat(_)))
            .count();
        assert_eq!(heartbeats, 2);
    }

    #[test]
    fn mcu_reboot_restarts_the_clock_and_samples_follow_the_new_time_base() {
        let mut h = Harness::new(LinkConfig::default(), McuSimConfig::default());
        h.run_ms(2_000);
        let mut config = *h.mcu.config();
        config.clock.offset_ns = -(h.now as i64) + 5_000_000; // restarts near 5 ms
        config.clock.skew_ppm = -30.0;
        h.mcu = McuSim::new(config, h.now);
        h.take_events();
        h.run_ms(3_000);
        let events = h.take_events();
        assert!(events.iter().any(|e| matches!(
            e,
            LinkEvent::Fault(Fault::McuReboot { .. } | Fault::ClockJump { .. })
        )));
        assert_eq!(h.link.counters().mcu_reboots, 1);
        let samples = encoders(&events);
        let last: Vec<_> = samples.iter().rev().take(500).collect();
        for s in last {
            let truth = config.clock.true_ns(s.mcu_time_us) as i64;
            assert!(
                (s.host_time_ns as i64 - truth).abs() < 500_000,
                "{} vs {truth}",
                s.host_time_ns
            );
        }
    }
}
