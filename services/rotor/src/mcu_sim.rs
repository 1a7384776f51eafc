//! A simulated rotor MCU speaking the MCU side of the protocol: its own clock (offset and
//! skew against the true time it is driven with), the rotor motor of `aeos-sim` (delay,
//! acceleration and speed limits), the absolute encoder, an optional IMU, the motor
//! watchdog, and hooks that drop or corrupt bytes for tests.
//!
//! It is driven with true time (the host's monotonic clock in a real-time test, virtual
//! time otherwise): [`McuSim::receive`] takes bytes from the host, [`McuSim::step`] emits
//! what is due; both append the bytes to send to a caller buffer.

use aeos_sim::motion::{EncoderSynth, Motor, MotorLimits, DEFAULT_TICKS_PER_REV};
use aeos_sim::SimRng;

use crate::frame::{encode_frame, FrameDecoder, MAX_WIRE};
use crate::messages::{status, Down, Encoder, Imu, McuHeartbeat, SyncReply, Up, MAX_MESSAGE_LEN};

/// The MCU's clock against true time: `mcu_ns = offset_ns + true_ns · (1 + skew_ppm·1e-6)`,
/// read in whole microseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct McuClock {
    pub offset_ns: i64,
    pub skew_ppm: f64,
}

impl McuClock {
    /// The MCU time (µs) at a true time; 0 before the MCU's epoch.
    pub fn mcu_us(&self, true_ns: u64) -> u64 {
        let skew = (true_ns as f64 * self.skew_ppm * 1e-6) as i128;
        let ns = i128::from(true_ns) + skew + i128::from(self.offset_ns);
        u64::try_from(ns.max(0) / 1000).unwrap_or(u64::MAX)
    }

    /// The true time (ns) at which the MCU clock reads `mcu_us`, to within a nanosecond.
    pub fn true_ns(&self, mcu_us: u64) -> u64 {
        let mcu_ns = i128::from(mcu_us) * 1000 - i128::from(self.offset_ns);
        let t = mcu_ns as f64 / (1.0 + self.skew_ppm * 1e-6);
        t.max(0.0) as u64
    }
}

/// Settings of the simulated MCU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct McuSimConfig {
    pub clock: McuClock,
    pub ticks_per_rev: u32,
    pub encoder_rate_hz: f64,
    /// 0 for no IMU.
    pub imu_rate_hz: f64,
    pub heartbeat_rate_hz: f64,
    /// No valid `MotorSpeed` for this long trips the watchdog (MCU ms).
    pub watchdog_ms: u32,
    /// The speed the watchdog holds (rad/s).
    pub safe_speed: f64,
    pub motor: MotorLimits,
    pub initial_angle: f64,
    /// Seed of the fault injection and the IMU noise.
    pub seed: u64,
}

impl Default for McuSimConfig {
    fn default() -> Self {
        Self {
            clock: McuClock {
                offset_ns: 7_300_000_123,
                skew_ppm: 50.0,
            },
            ticks_per_rev: DEFAULT_TICKS_PER_REV,
            encoder_rate_hz: 500.0,
            imu_rate_hz: 0.0,
            heartbeat_rate_hz: 10.0,
            watchdog_ms: 200,
            safe_speed: 0.0,
            motor: MotorLimits::default(),
            initial_angle: 0.0,
            seed: 1,
        }
    }
}

/// Faults to inject, changeable at any time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FaultInjection {
    /// Probability that a byte to the host is dropped.
    pub tx_drop_probability: f64,
    /// Probability that a byte to the host has one bit flipped.
    pub tx_corrupt_probability: f64,
    /// Probability that a byte from the host has one bit flipped.
    pub rx_corrupt_probability: f64,
    /// Send nothing (the MCU hangs or the cable's data lines break).
    pub mute: bool,
    /// Ignore everything received.
    pub deaf: bool,
}

/// What the simulated MCU has done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct McuCounters {
    pub rx_frames: u64,
    pub rx_crc_errors: u64,
    pub rx_dropped: u64,
    pub commands: u64,
    pub watchdog_trips: u64,
    pub sync_replies: u64,
    pub tx_frames: u64,
    pub tx_bytes_dropped: u64,
    pub tx_bytes_corrupted: u64,
}

/// The simulated MCU; see the module documentation.
#[derive(Debug, Clone)]
pub struct McuSim {
    config: McuSimConfig,
    motor: Motor,
    encoder: EncoderSynth,
    decoder: FrameDecoder,
    rng: SimRng,
    faults: FaultInjection,
    counters: McuCounters,
    tx_seq: u16,
    /// Whether the opening 0x00 has been sent.
    opened: bool,
    next_encoder_ns: u64,
    next_imu_ns: u64,
    next_heartbeat_ns: u64,
    /// True time of the last valid command (None: none since boot).
    last_command_ns: Option<u64>,
    last_command_seq: u16,
    watchdog_tripped: bool,
    status: u32,
    now_ns: u64,
}

impl McuSim {
    /// An MCU booted at true time `true_ns`, motor at rest, watchdog tripped until the
    /// first command. Panics on non-positive rates or motor limits (test configuration).
    pub fn new(config: McuSimConfig, true_ns: u64) -> Self {
        assert!(config.encoder_rate_hz > 0.0 && config.heartbeat_rate_hz > 0.0);
        let mut motor = Motor::new(config.motor, config.initial_angle, true_ns);
        motor.command(true_ns, config.safe_speed);
        Self {
            config,
            motor,
            encoder: EncoderSynth::new(config.ticks_per_rev),
            decoder: FrameDecoder::new(),
            rng: SimRng::new(config.seed),
            faults: FaultInjection::default(),
            counters: McuCounters::default(),
            tx_seq: 0,
            opened: false,
            next_encoder_ns: true_ns,
            next_imu_ns: true_ns,
            next_heartbeat_ns: true_ns,
            last_command_ns: None,
            last_command_seq: 0,
            watchdog_tripped: true,
            status: status::WATCHDOG_TRIPPED,
            now_ns: true_ns,
        }
    }

    pub fn config(&self) -> &McuSimConfig {
        &self.config
    }

    pub fn faults_mut(&mut self) -> &mut FaultInjection {
        &mut self.faults
    }

    pub fn counters(&self) -> &McuCounters {
        &self.counters
    }

    pub fn motor(&self) -> &Motor {
        &self.motor
    }

    pub fn watchdog_tripped(&self) -> bool {
        self.watchdog_tripped
    }

    /// The heartbeat's status bits now.
    pub fn status(&self) -> u32 {
        self.status
    }

    /// The MCU clock at a true time (µs).
    pub fn mcu_time_us(&self, true_ns: u64) -> u64 {
        self.config.clock.mcu_us(true_ns)
    }

    /// The host's bytes arrived at `true_ns`: first emits what was due before, then acts on
    /// each frame (commands take effect, sync requests are answered at once).
    pub fn receive(&mut self, bytes: &[u8], true_ns: u64, out: &mut Vec<u8>) {
        self.step(true_ns, out);
        if self.faults.deaf {
            return;
        }
        let mut decoder = std::mem::take(&mut self.decoder);
        let mut chunk = [0u8; 256];
        for part in bytes.chunks(chunk.len()) {
            let chunk = &mut chunk[..part.len()];
            chunk.copy_from_slice(part);
            if self.faults.rx_corrupt_probability > 0.0 {
                for b in chunk.iter_mut() {
                    if self.rng.uniform() < self.faults.rx_corrupt_probability {
                        *b ^= 1 << (self.rng.next_u64() % 8);
                    }
                }
            }
            decoder.push(chunk, |r| match r {
                Ok(payload) => self.frame(payload, true_ns, out),
                Err(_) => self.counters.rx_crc_errors += 1,
            });
        }
        self.decoder = decoder;
    }

    fn frame(&mut self, payload: &[u8], true_ns: u64, out: &mut Vec<u8>) {
        let (header, message) = match Down::decode(payload) {
            Ok(x) => x,
            Err(_) => {
                self.counters.rx_dropped += 1;
                return;
            }
        };
        self.counters.rx_frames += 1;
        match message {
            Down::MotorSpeed(m) => {
                let v = f64::from(m.angular_velocity_rad_s);
                if !v.is_finite() {
                    self.status |= status::COMMAND_REJECTED;
                    return;
                }
                self.status &= !status::COMMAND_REJECTED;
                let limit = self.config.motor.max_speed;
                if v.abs() > limit {
                    self.status |= status::SPEED_CLAMPED;
                } else {
                    self.status &= !status::SPEED_CLAMPED;
                }
                self.motor.command(true_ns, v.clamp(-limit, limit));
                self.counters.commands += 1;
                self.last_command_ns = Some(true_ns);
                self.last_command_seq = header.seq;
                if self.watchdog_tripped {
                    self.watchdog_tripped = false;
                    self.status &= !status::WATCHDOG_TRIPPED;
                }
            }
            Down::SyncRequest(m) => {
                let t = self.mcu_time_us(true_ns);
                let reply = Up::SyncReply(SyncReply {
                    host_time_ns: m.host_time_ns,
                    mcu_rx_time_us: t,
                    mcu_tx_time_us: t,
                });
                self.counters.sync_replies += 1;
                self.send(&reply, out);
            }
            Down::Heartbeat(_) => {}
        }
    }

    /// Advances to `true_ns`: the watchdog, then every encoder, IMU and heartbeat message
    /// due, each stamped and sampled at its own instant.
    pub fn step(&mut self, true_ns: u64, out: &mut Vec<u8>) {
        if true_ns < self.now_ns {
            return;
        }
        if !self.opened {
            self.opened = true;
            self.push_wire(&[0], out);
        }
        let encoder_period = (1e9 / self.config.encoder_rate_hz).max(1.0) as u64;
        let heartbeat_period = (1e9 / self.config.heartbeat_rate_hz).max(1.0) as u64;
        let imu_period = (self.config.imu_rate_hz > 0.0)
            .then(|| (1e9 / self.config.imu_rate_hz).max(1.0) as u64);
        if imu_period.is_some() {
            self.status |= status::IMU_PRESENT;
        }
        loop {
            let watchdog = self.watchdog_deadline();
            let imu = imu_period.map_or(u64::MAX, |_| self.next_imu_ns);
            let next = self
                .next_encoder_ns
                .min(self.next_heartbeat_ns)
                .min(imu)
                .min(watchdog);
            if next > true_ns {
                break;
            }
            self.motor.advance(next);
            if next == watchdog {
                self.trip_watchdog(next);
            } else if next == self.next_encoder_ns {
                let m = Up::Encoder(Encoder {
                    mcu_time_us: self.mcu_time_us(next),
                    ticks: self.encoder.ticks(self.motor.angle()),
                    ticks_per_rev: self.encoder.ticks_per_rev(),
                    speed_mrad_s: (self.motor.speed() * 1000.0).round() as i32,
                });
                self.send(&m, out);
                self.next_encoder_ns += encoder_period;
            } else if next == self.next_heartbeat_ns {
                let m = Up::Heartbeat(McuHeartbeat {
                    mcu_time_us: self.mcu_time_us(next),
                    status: self.status,
                    last_command_seq: self.last_command_seq,
                    rx_crc_errors: u32::try_from(self.counters.rx_crc_errors).unwrap_or(u32::MAX),
                    rx_dropped: u32::try_from(self.counters.rx_dropped).unwrap_or(u32::MAX),
                });
                self.send(&m, out);
                self.next_heartbeat_ns += heartbeat_period;
            } else if let Some(p) = imu_period {
                let noise = |rng: &mut SimRng, s: f64| (rng.normal() * s) as f32;
                let mcu_time_us = self.mcu_time_us(next);
                let n = &mut self.rng;
                let m = Up::Imu(Imu {
                    mcu_time_us,
                    accel: [noise(n, 0.02), noise(n, 0.02), 9.80665 + noise(n, 0.02)],
                    gyro: [noise(n, 0.002), noise(n, 0.002), noise(n, 0.002)],
                });
                self.send(&m, out);
                self.next_imu_ns += p;
            }
        }
        self.motor.advance(true_ns);
        self.now_ns = true_ns;
    }

    /// True time at which the watchdog trips, `u64::MAX` while tripped.
    fn watchdog_deadline(&self) -> u64 {
        match (self.watchdog_tripped, self.last_command_ns) {
            (false, Some(t)) => {
                // The watchdog counts MCU milliseconds.
                let c = self.config.clock;
                let limit = c.mcu_us(t) + u64::from(self.config.watchdog_ms) * 1000;
                c.true_ns(limit).max(t + 1)
            }
            _ => u64::MAX,
        }
    }

    fn trip_watchdog(&mut self, true_ns: u64) {
        self.watchdog_tripped = true;
        self.status |= status::WATCHDOG_TRIPPED;
        self.counters.watchdog_trips += 1;
        self.motor.command(true_ns, self.config.safe_speed);
        tracing::debug!(true_ns, "mcu sim: watchdog tripped");
    }

    fn send(&mut self, message: &Up, out: &mut Vec<u8>) {
        let mut payload = [0u8; MAX_MESSAGE_LEN];
        let mut wire = [0u8; MAX_WIRE];
        let Some(n) = message
            .encode(self.tx_seq, &mut payload)
            .ok()
            .and_then(|n| encode_frame(&payload[..n], &mut wire).ok())
        else {
            return;
        };
        self.tx_seq = self.tx_seq.wrapping_add(1);
        self.counters.tx_frames += 1;
        self.push_wire(&wire[..n], out);
    }

    fn push_wire(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        if self.faults.mute {
            return;
        }
        for &b in bytes {
            if self.faults.tx_drop_probability > 0.0
                && self.rng.uniform() < self.faults.tx_drop_probability
            {
                self.counters.tx_bytes_dropped += 1;
                continue;
            }
            let mut b = b;
            if self.faults.tx_corrupt_probability > 0.0
                && self.rng.uniform() < self.faults.tx_corrupt_probability
            {
                b ^= 1 << (self.rng.next_u64() % 8);
                self.counters.tx_bytes_corrupted += 1;
            }
            out.push(b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::MotorSpeed;

    const MS: u64 = 1_000_000;

    fn command(seq: u16, speed: f32) -> Vec<u8> {
        let mut p = [0u8; 64];
        let n = Down::MotorSpeed(MotorSpeed {
            host_time_ns: 0,
            angular_velocity_rad_s: speed,
        })
        .encode(seq, &mut p)
        .unwrap();
        let mut w = [0u8; MAX_WIRE];
        let m = encode_frame(&p[..n], &mut w).unwrap();
        let mut v = vec![0];
        v.extend_from_slice(&w[..m]);
        v
    }

    fn heartbeats(bytes: &[u8]) -> Vec<McuHeartbeat> {
        let mut d = FrameDecoder::new();
        let mut out = Vec::new();
        d.push(bytes, |r| {
            if let Ok((_, Up::Heartbeat(h))) = Up::decode(r.unwrap()) {
                out.push(h);
            }
        });
        out
    }

    #[test]
    fn watchdog_fires_after_its_period_without_commands_and_holds_the_safe_speed() {
        let config = McuSimConfig {
            safe_speed: 1.5,
            ..McuSimConfig::default()
        };
        let t0 = 10_000 * MS;
        let mut mcu = McuSim::new(config, t0);
        let mut out = Vec::new();
        // Boots tripped, at the safe speed.
        assert!(mcu.watchdog_tripped());
        mcu.receive(&command(1, 6.0), t0 + MS, &mut out);
        assert!(!mcu.watchdog_tripped());
        // Commands every 50 ms for a second keep it happy.
        let mut t = t0 + MS;
        for k in 0..20u16 {
            t += 50 * MS;
            mcu.receive(&command(2 + k, 6.0), t, &mut out);
        }
        assert!(!mcu.watchdog_tripped());
        assert!((mcu.motor().speed() - 6.0).abs() < 1e-9);
        // Silence: 200 MCU ms (the clock runs 50 ppm fast, so 10 µs less true time).
        out.clear();
        mcu.step(t + 199 * MS, &mut out);
        assert!(!mcu.watchdog_tripped());
        mcu.step(t + 200 * MS, &mut out);
        assert!(mcu.watchdog_tripped());
        assert_eq!(mcu.counters().watchdog_trips, 1);
        // The motor goes to the safe speed within delay + ramp: (6 − 1.5) / 40 s.
        mcu.step(t + 200 * MS + 20 * MS + 113 * MS, &mut out);
        assert!(
            (mcu.motor().speed() - 1.5).abs() < 1e-9,
            "{}",
            mcu.motor().speed()
        );
        mcu.step(t + 2_000 * MS, &mut out);
        assert!((mcu.motor().speed() - 1.5).abs() < 1e-9);
        let hb = heartbeats(&out);
        assert!(hb.len() >= 17);
        assert!(hb.last().unwrap().status & status::WATCHDOG_TRIPPED != 0);
        assert_eq!(hb.last().unwrap().last_command_seq, 21);
        // A command clears it.
        mcu.receive(&command(30, -2.0), t + 2_001 * MS, &mut out);
        assert!(!mcu.watchdog_tripped());
        mcu.step(t + 2_151 * MS, &mut out);
        assert!((mcu.motor().speed() + 2.0).abs() < 1e-9);
    }

    #[test]
    fn non_finite_and_excessive_commands_are_flagged() {
        let t0 = 1_000 * MS;
        let mut mcu = McuSim::new(McuSimConfig::default(), t0);
        let mut out = Vec::new();
        mcu.receive(&command(1, f32::NAN), t0 + MS, &mut out);
        assert!(mcu.watchdog_tripped(), "NaN must not feed the watchdog");
        assert!(mcu.status() & status::COMMAND_REJECTED != 0);
        mcu.receive(&command(2, 1e6), t0 + 2 * MS, &mut out);
        assert!(mcu.status() & status::SPEED_CLAMPED != 0);
        mcu.step(t0 + 100 * MS, &mut out);
        assert_eq!(mcu.motor().target(), mcu.config().motor.max_speed);
    }

    #[test]
    fn encoder_stream_is_at_its_rate_with_consistent_ticks_and_times() {
        let t0 = 3_000 * MS;
        let mut mcu = McuSim::new(McuSimConfig::default(), t0);
        let mut out = Vec::new();
        mcu.receive(&command(1, 4.0), t0, &mut out);
        // Coarse steps: samples are still taken at their own instants.
        for k in 1..=10 {
            mcu.step(t0 + k * 100 * MS, &mut out);
        }
        let mut d = FrameDecoder::new();
        let mut samples = Vec::new();
        d.push(&out, |r| {
            if let Ok((_, Up::Encoder(e))) = Up::decode(r.unwrap()) {
                samples.push(e);
            }
        });
        assert_eq!(samples.len(), 501);
        let clock = mcu.config().clock;
        let enc = EncoderSynth::new(mcu.config().ticks_per_rev);
        for (i, s) in samples.iter().enumerate() {
            let true_ns = t0 + i as u64 * 2 * MS;
            assert_eq!(s.mcu_time_us, clock.mcu_us(true_ns));
            assert_eq!(s.ticks, enc.ticks(mcu.motor().angle_at(true_ns)));
        }
    }
}
