//! `[rotor]` of the onboard configuration.

use serde::{Deserialize, Serialize};

use crate::clock_sync::ClockSyncConfig;
use crate::link::LinkConfig;

/// The rotor service's settings. Every field has a default; see each field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RotorServiceConfig {
    /// Serial device of the MCU (default "/dev/ttyACM0").
    pub port: String,
    /// Baud rate (default 921600; 1200..=12_000_000). USB CDC ignores it, a UART does not.
    pub baud: u32,
    /// Read timeout of the port, us (default 1000; 50..=100000). The service sleeps until
    /// the MCU sends or a command comes, so this only bounds a read after a wake-up.
    pub read_timeout_us: u64,
    /// The MCU's motor watchdog, ms (default 200; 20..=5000). Documented here so that the
    /// host's settings can be checked against it; the MCU's firmware holds the value.
    pub watchdog_ms: u64,
    /// The speed the MCU's watchdog holds, rad/s (default 0; |v| <= 20).
    pub safe_speed: f64,
    /// No frame for this long and the link is stale, ms (default 300; 20..=10000).
    pub stale_after_ms: u64,
    /// Period of clock sync requests, ms (default 200, i.e. 5 Hz; 100..=500 for 2..10 Hz).
    pub sync_period_ms: u64,
    /// Exchanges in the clock filter's window (default 128; 8..=128).
    pub sync_window: usize,
    /// The last command is repeated at this period, ms (default 50; 10..=1000) ...
    pub command_resend_ms: u64,
    /// ... for this long after it came; then the MCU's watchdog takes over, ms (default
    /// 300; 0..=5000).
    pub command_hold_ms: u64,
    /// Encoder resolution the MCU must report (default 4096; 0 accepts any; else
    /// 16..=1<<24).
    pub ticks_per_rev: u32,
    /// First delay before reopening a lost port, ms (default 100; 10..=10000) ...
    pub reconnect_min_ms: u64,
    /// ... doubling up to this, ms (default 2000; reconnect_min_ms..=60000).
    pub reconnect_max_ms: u64,
    /// Publish the MCU's encoder and IMU samples (default true). False: commands are
    /// forwarded only, for a run where another source (the simulator) owns `sensor/encoder`.
    pub publish_samples: bool,
    /// A JSON file the service writes, when it stops, how long the commands took to reach
    /// the serial line (default: none).
    pub latency_report: Option<std::path::PathBuf>,
}

impl Default for RotorServiceConfig {
    fn default() -> Self {
        Self {
            port: "/dev/ttyACM0".to_string(),
            baud: 921_600,
            read_timeout_us: 1000,
            watchdog_ms: 200,
            safe_speed: 0.0,
            stale_after_ms: 300,
            sync_period_ms: 200,
            sync_window: 128,
            command_resend_ms: 50,
            command_hold_ms: 300,
            ticks_per_rev: aeos_sim::motion::DEFAULT_TICKS_PER_REV,
            reconnect_min_ms: 100,
            reconnect_max_ms: 2_000,
            publish_samples: true,
            latency_report: None,
        }
    }
}

/// A field of `[rotor]` out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("[rotor] {field} = {value} is out of range {range}")]
    OutOfRange {
        field: &'static str,
        value: String,
        range: &'static str,
    },
    #[error("[rotor] port must name a device, got an empty string")]
    EmptyPort,
}

fn check<T: PartialOrd + std::fmt::Display>(
    field: &'static str,
    value: T,
    lo: T,
    hi: T,
    range: &'static str,
) -> Result<(), ConfigError> {
    if value >= lo && value <= hi {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            field,
            value: value.to_string(),
            range,
        })
    }
}

impl RotorServiceConfig {
    /// Checks every field against its documented range; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.port.trim().is_empty() {
            return Err(ConfigError::EmptyPort);
        }
        check("baud", self.baud, 1_200, 12_000_000, "1200..=12000000")?;
        check(
            "read_timeout_us",
            self.read_timeout_us,
            50,
            100_000,
            "50..=100000",
        )?;
        check("watchdog_ms", self.watchdog_ms, 20, 5_000, "20..=5000")?;
        // `!(x <= 20)` also rejects NaN.
        if !(self.safe_speed.abs() <= 20.0) {
            return Err(ConfigError::OutOfRange {
                field: "safe_speed",
                value: self.safe_speed.to_string(),
                range: "-20.0..=20.0",
            });
        }
        check(
            "stale_after_ms",
            self.stale_after_ms,
            20,
            10_000,
            "20..=10000",
        )?;
        check("sync_period_ms", self.sync_period_ms, 100, 500, "100..=500")?;
        check("sync_window", self.sync_window, 8, 128, "8..=128")?;
        check(
            "command_resend_ms",
            self.command_resend_ms,
            10,
            1_000,
            "10..=1000",
        )?;
        check(
            "command_hold_ms",
            self.command_hold_ms,
            0,
            5_000,
            "0..=5000",
        )?;
        if self.ticks_per_rev != 0 {
            check(
                "ticks_per_rev",
                self.ticks_per_rev,
                16,
                1 << 24,
                "0 or 16..=16777216",
            )?;
        }
        check(
            "reconnect_min_ms",
            self.reconnect_min_ms,
            10,
            10_000,
            "10..=10000",
        )?;
        if self.reconnect_max_ms < self.reconnect_min_ms || self.reconnect_max_ms > 60_000 {
            return Err(ConfigError::OutOfRange {
                field: "reconnect_max_ms",
                value: self.reconnect_max_ms.to_string(),
                range: "reconnect_min_ms..=60000",
            });
        }
        Ok(())
    }

    /// The link settings these give.
    pub fn link_config(&self) -> LinkConfig {
        const MS: u64 = 1_000_000;
        LinkConfig {
            stale_after_ns: self.stale_after_ms * MS,
            sync_period_ns: self.sync_period_ms * MS,
            heartbeat_period_ns: 100 * MS,
            command_resend_ns: self.command_resend_ms * MS,
            command_hold_ns: self.command_hold_ms * MS,
            expected_ticks_per_rev: self.ticks_per_rev,
            clock: ClockSyncConfig {
                window: self.sync_window,
                ..ClockSyncConfig::default()
            },
            ..LinkConfig::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_parse_from_an_empty_table() {
        let c = RotorServiceConfig::default();
        c.validate().unwrap();
        let parsed: RotorServiceConfig = toml::from_str("").unwrap();
        assert_eq!(parsed, c);
        let parsed: RotorServiceConfig =
            toml::from_str("port = \"/dev/ttyUSB1\"\nsync_period_ms = 100").unwrap();
        assert_eq!(parsed.port, "/dev/ttyUSB1");
        assert_eq!(parsed.sync_period_ms, 100);
        assert_eq!(parsed.baud, 921_600);
        assert!(toml::from_str::<RotorServiceConfig>("bogus = 1").is_err());
        assert_eq!(c.link_config().stale_after_ns, 300_000_000);
    }

    #[test]
    fn each_out_of_range_field_is_named() {
        type Set = Box<dyn Fn(&mut RotorServiceConfig)>;
        let cases: Vec<(&str, Set)> = vec![
            ("baud", Box::new(|c| c.baud = 0)),
            ("read_timeout_us", Box::new(|c| c.read_timeout_us = 0)),
            ("watchdog_ms", Box::new(|c| c.watchdog_ms = 10)),
            ("safe_speed", Box::new(|c| c.safe_speed = f64::NAN)),
            ("safe_speed", Box::new(|c| c.safe_speed = 30.0)),
            ("stale_after_ms", Box::new(|c| c.stale_after_ms = 50_000)),
            ("sync_period_ms", Box::new(|c| c.sync_period_ms = 1_000)),
            ("sync_window", Box::new(|c| c.sync_window = 500)),
            ("command_resend_ms", Box::new(|c| c.command_resend_ms = 0)),
            ("command_hold_ms", Box::new(|c| c.command_hold_ms = 9_000)),
            ("ticks_per_rev", Box::new(|c| c.ticks_per_rev = 3)),
            ("reconnect_min_ms", Box::new(|c| c.reconnect_min_ms = 1)),
            ("reconnect_max_ms", Box::new(|c| c.reconnect_max_ms = 50)),
        ];
        for (field, set) in cases {
            let mut c = RotorServiceConfig::default();
            set(&mut c);
            let e = c.validate().unwrap_err();
            assert!(
                matches!(&e, ConfigError::OutOfRange { field: f, .. } if *f == field),
                "{field}: {e}"
            );
            assert!(e.to_string().contains(field));
        }
        let c = RotorServiceConfig {
            port: " ".into(),
            ..RotorServiceConfig::default()
        };
        assert_eq!(c.validate(), Err(ConfigError::EmptyPort));
    }
}
