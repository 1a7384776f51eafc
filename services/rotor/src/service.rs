//! `aeos service rotor`: the rotor link as a process. Publishes `sensor/encoder` (and
//! `sensor/imu` when the MCU has an IMU) in host monotonic time, and forwards
//! `control/motor` commands to the MCU.

use std::time::Duration;

use aeos_bus::{Bus, BusError, ServiceCounters, StatusReporter};
use aeos_types::{
    monotonic_ns, AccelUnit, GyroUnit, MonotonicClock, MotorCommand, RawEncoder, RawImu, Stage,
};

use crate::config::{ConfigError, RotorServiceConfig};
use crate::driver::RotorDriver;
use crate::link::{Link, LinkEvent};
use crate::serial::{open_port, Backoff, Port, PortSupervisor, SerialError};

/// Why the rotor service stopped.
#[derive(Debug, thiserror::Error)]
pub enum RotorError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("rotor service: {0}")]
    Bus(#[from] BusError),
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
    let timeout = Duration::from_millis(config.read_timeout_ms);
    let opener = move || -> Result<Box<dyn Port>, SerialError> {
        Ok(Box::new(open_port(&path, baud, timeout)?))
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
    while !bus.termination_requested() {
        let mut latest = None;
        commands.drain(|c| latest = Some(c.angular_velocity))?;
        if let Some(v) = latest {
            driver.set_motor_speed(v);
        }
        driver.step(&mut |event| {
            let result = match event {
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
    Ok(())
}
