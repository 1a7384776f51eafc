//! `aeos service rotor`: the rotor link as a process. Publishes `sensor/encoder` (and
//! `sensor/imu` when the MCU has an IMU) in host monotonic time, and forwards
//! `control/motor` commands to the MCU.

use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::Arc;
use std::time::Duration;

use aeos_bus::{Bus, BusError, ExternalFd, ServiceCounters, StatusReporter};
use aeos_types::{
    monotonic_ns, AccelUnit, GyroUnit, MonotonicClock, MotorCommand, RawEncoder, RawImu, Stage,
};

use crate::config::{ConfigError, RotorServiceConfig};
use crate::driver::RotorDriver;
use crate::link::{Link, LinkEvent};
use crate::serial::{open_native_port, Backoff, Port, PortSupervisor, SerialError};

/// The longest the service sleeps when neither the MCU nor the controller wakes it: the
/// link's own timers (sync requests, heartbeats, resends, staleness) run at this grain.
const IDLE_WAKE: Duration = Duration::from_millis(5);

/// Why the rotor service stopped.
#[derive(Debug, thiserror::Error)]
pub enum RotorError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("rotor service: {0}")]
    Bus(#[from] BusError),
    #[error("rotor service: latency histogram: {0}")]
    Histogram(#[from] hdrhistogram::CreationError),
}

/// Runs until the bus asks to terminate. Port trouble never ends it: a missing or lost port
/// is reported (stale, disconnected) and reopened with backoff.
pub fn run(bus: &Bus, config: RotorServiceConfig) -> Result<(), RotorError> {
    config.validate()?;
    let mut encoder_out = bus.publisher::<RawEncoder>()?;
    let mut imu_out = bus.publisher::<RawImu>()?;
    let commands = bus.subscriber::<MotorCommand>()?;
    let mut status = StatusReporter::new(bus, "rotor", Duration::from_secs(1))?;

    let (path, baud) = (config.port.clone(), config.baud);
    let timeout = Duration::from_micros(config.read_timeout_us);
    // The open port's descriptor, for the waiter to wake on its data.
    let port_fd = Arc::new(AtomicI32::new(-1));
    let fd_slot = Arc::clone(&port_fd);
    let opener = move || -> Result<Box<dyn Port>, SerialError> {
        let port = open_native_port(&path, baud, timeout)?;
        fd_slot.store(port.as_raw_fd(), Ordering::Relaxed);
        Ok(Box::new(port))
    };
    let supervisor = PortSupervisor::new(
        config.port.clone(),
        opener,
        Backoff::new(
            Duration::from_millis(config.reconnect_min_ms),
            Duration::from_millis(config.reconnect_max_ms),
        ),
    );
    let link = Link::new(config.link_config(), monotonic_ns());
    let mut driver = RotorDriver::new(link, supervisor, MonotonicClock);
    tracing::info!(port = %config.port, baud = config.baud, "rotor: starting");

    let (mut encoder_seq, mut imu_seq, mut publish_errors) = (0u64, 0u64, 0u64);
    let mut latency = CommandLatency::new()?;
    let publish_samples = config.publish_samples;
    let waiter = bus.waiter()?;
    let _commands_wake = waiter.attach(&commands)?;
    while !bus.termination_requested() {
        // Asleep until the MCU sends, a command comes, or the link has something due.
        if driver.port().is_open() {
            if let Some(fd) = ExternalFd::borrowed(port_fd.load(Ordering::Relaxed)) {
                let _port_wake = waiter.attach_fd(&fd)?;
                waiter.wait(IDLE_WAKE)?;
            }
        }
        let mut latest = None;
        commands.drain(|c| latest = Some(*c))?;
        if let Some(command) = latest {
            driver.set_motor_speed(command.angular_velocity);
            // Straight onto the line, not after the next read's timeout.
            if driver.send_now(&mut |_| {}) {
                latency.record(&command.trace, monotonic_ns());
            }
        }
        driver.step(&mut |event| {
            let result = match event {
                LinkEvent::Encoder(_) | LinkEvent::Imu(_) if !publish_samples => Ok(()),
                LinkEvent::Encoder(s) => {
                    let mut m: RawEncoder = bytemuck::Zeroable::zeroed();
                    m.time_ns = s.host_time_ns;
                    m.ticks = s.ticks;
                    m.ticks_per_rev = s.ticks_per_rev;
                    m.trace.origin_time_ns = s.host_time_ns;
                    m.trace.seq = encoder_seq;
                    encoder_seq += 1;
                    m.trace.stamp(Stage::Source, monotonic_ns());
                    encoder_out.publish_copy(&m).map(|_| ())
                }
                LinkEvent::Imu(s) => {
                    let mut m: RawImu = bytemuck::Zeroable::zeroed();
                    m.time_ns = s.host_time_ns;
                    m.accel = s.accel.map(f64::from);
                    m.gyro = s.gyro.map(f64::from);
                    m.accel_unit = AccelUnit::MetersPerSecond2 as u32;
                    m.gyro_unit = GyroUnit::RadiansPerSecond as u32;
                    m.trace.origin_time_ns = s.host_time_ns;
                    m.trace.seq = imu_seq;
                    imu_seq += 1;
                    m.trace.stamp(Stage::Source, monotonic_ns());
                    imu_out.publish_copy(&m).map(|_| ())
                }
                _ => Ok(()),
            };
            if let Err(e) = result {
                publish_errors += 1;
                if publish_errors == 1 {
                    tracing::warn!("rotor: cannot publish: {e}");
                }
            }
        });
        let c = driver.link().counters();
        status.maybe_report(&ServiceCounters {
            messages_in: c.frames_rx + commands.stats().received,
            messages_out: encoder_out.stats().sent + imu_out.stats().sent,
            drops: encoder_out.stats().dropped + imu_out.stats().dropped + publish_errors,
            sequence_gaps: c.sequence_gaps,
            input_errors: c.input_errors(),
        });
    }
    tracing::info!(counters = ?driver.link().counters(), "rotor: stopping");
    tracing::info!("rotor: stopped ({})", latency.summary());
    if let Some(path) = &config.latency_report {
        if let Err(e) = std::fs::write(path, latency.json()) {
            tracing::warn!("rotor: cannot write {}: {e}", path.display());
        }
    }
    Ok(())
}

/// How long commands took to reach the serial line: from the sensor data that started
/// their chain (the trace's source stamp) and from the controller's publication.
struct CommandLatency {
    from_source: Histogram,
    from_controller: Histogram,
}

type Histogram = hdrhistogram::Histogram<u64>;

impl CommandLatency {
    fn new() -> Result<Self, hdrhistogram::CreationError> {
        Ok(Self {
            from_source: Histogram::new(3)?,
            from_controller: Histogram::new(3)?,
        })
    }

    fn record(&mut self, trace: &aeos_types::Trace, written_ns: u64) {
        if let Some(source) = trace.stamp_of(Stage::Source) {
            let _ = self
                .from_source
                .record(written_ns.saturating_sub(source).max(1));
        }
        if let Some(controller) = trace.stamp_of(Stage::Controller) {
            let _ = self
                .from_controller
                .record(written_ns.saturating_sub(controller).max(1));
        }
    }

    /// `{"commands": n, "source_to_serial_us": {...}, "controller_to_serial_us": {...}}`,
    /// each with n, p50, p90, p99, p999 and max in microseconds.
    fn json(&self) -> String {
        let quantiles = |h: &Histogram| {
            serde_json::json!({
                "n": h.len(),
                "p50": h.value_at_quantile(0.5) / 1000,
                "p90": h.value_at_quantile(0.9) / 1000,
                "p99": h.value_at_quantile(0.99) / 1000,
                "p999": h.value_at_quantile(0.999) / 1000,
                "max": h.max() / 1000,
            })
        };
        serde_json::json!({
            "commands": self.from_controller.len(),
            "source_to_serial_us": quantiles(&self.from_source),
            "controller_to_serial_us": quantiles(&self.from_controller),
        })
        .to_string()
    }

    fn summary(&self) -> String {
        let us = |h: &hdrhistogram::Histogram<u64>, q: f64| h.value_at_quantile(q) as f64 / 1e3;
        format!(
            "{} commands written; source to serial p50 {:.1} us, p99 {:.1} us; controller to serial p50 {:.1} us, p99 {:.1} us",
            self.from_controller.len(),
            us(&self.from_source, 0.5),
            us(&self.from_source, 0.99),
            us(&self.from_controller, 0.5),
            us(&self.from_controller, 0.99),
        )
    }
}
