//! `MavlinkServiceConfig`: where the autopilot is, who we are on the link, and the timing.

use serde::{Deserialize, Serialize};

use crate::MavlinkError;

/// `MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY` (197), the component id MAVLink reserves for an
/// odometry source such as ours.
pub const MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY: u8 = 197;

/// Which clock `ODOMETRY.time_usec` is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TimeBase {
    /// Our own `CLOCK_MONOTONIC` (time since boot), and we answer the autopilot's TIMESYNC
    /// requests so that it maps our stamps onto its clock itself. This is what PX4 does with
    /// `ODOMETRY.time_usec`: `timestamp_sample = _mavlink_timesync.sync_stamp(time_usec)`,
    /// which adds its own estimate of our offset once its TIMESYNC filter has converged
    /// (and uses the arrival time until then).
    #[default]
    Companion,
    /// The autopilot's clock: our stamp plus the offset we measure with our own TIMESYNC
    /// requests; our monotonic time until the autopilot has answered one. We do not answer
    /// the autopilot's TIMESYNC requests in this mode, so that an autopilot that converts
    /// (PX4) does not convert twice.
    Autopilot,
}

impl TimeBase {
    pub fn as_str(self) -> &'static str {
        match self {
            TimeBase::Companion => "companion",
            TimeBase::Autopilot => "autopilot",
        }
    }
}

/// `aeos service mavlink`'s configuration (`[mavlink]` in TOML). Every field has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MavlinkServiceConfig {
    /// The link, in the `mavlink` crate's syntax: `udpin:<addr>:<port>` (listen; replies go
    /// to the last sender), `udpout:<addr>:<port>` (send to), `udpbcast:<addr>:<port>`,
    /// `serial:<device>:<baud>`. Default `udpin:0.0.0.0:14540`:
    /// PX4 SITL's onboard link sends to port 14540 on the local host (where MAVSDK and
    /// MAVROS listen), so we listen there and answer its source port.
    pub address: String,
    /// Our MAVLink system id: the vehicle's (the autopilot's) own, as for any onboard
    /// component. Default 1.
    pub system_id: u8,
    /// Our component id. Default 197 (`MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY`).
    pub component_id: u8,
    /// The autopilot's system id whose heartbeats and TIMESYNC we follow; 0 = any. Default 1.
    pub autopilot_system_id: u8,
    /// Period of our HEARTBEAT, ms. Default 1000 (1 Hz, as MAVLink asks).
    pub heartbeat_period_ms: u64,
    /// The autopilot counts as lost when no heartbeat came for this long, ms. Default 3000.
    pub autopilot_timeout_ms: u64,
    /// The clock of `ODOMETRY.time_usec`. Default `companion` (see [`TimeBase`]).
    pub time_base: TimeBase,
    /// Period of our TIMESYNC requests, ms; 0 = never send any. Default 1000.
    pub timesync_period_ms: u64,
    /// TIMESYNC answers that took longer than this round trip are not used, ms. Default 50.
    pub timesync_max_rtt_ms: u64,
    /// A position that jumps farther than this from where the last velocity predicts
    /// counts as an estimator reset (`reset_counter` + 1), m. Default 1.0.
    pub reset_jump_m: f64,
    /// Quality points taken off per degenerate direction of the LIO's report (100 with
    /// none). Default 15.
    pub degenerate_quality_penalty: u8,
}

impl Default for MavlinkServiceConfig {
    fn default() -> Self {
        Self {
            address: "udpin:0.0.0.0:14540".to_string(),
            system_id: 1,
            component_id: MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY,
            autopilot_system_id: 1,
            heartbeat_period_ms: 1000,
            autopilot_timeout_ms: 3000,
            time_base: TimeBase::Companion,
            timesync_period_ms: 1000,
            timesync_max_rtt_ms: 50,
            reset_jump_m: 1.0,
            degenerate_quality_penalty: 15,
        }
    }
}

impl MavlinkServiceConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), MavlinkError> {
        let bad = |field: &'static str, reason: String| Err(MavlinkError::Config { field, reason });
        let scheme = self.address.split(':').next().unwrap_or("");
        const SCHEMES: [&str; 4] = ["udpin", "udpout", "udpbcast", "serial"];
        if !SCHEMES.contains(&scheme) || self.address.split(':').count() < 3 {
            return bad(
                "address",
                format!(
                    "{:?} is not <{}>:<host or device>:<port or baud>",
                    self.address,
                    SCHEMES.join("|")
                ),
            );
        }
        if self.system_id == 0 {
            return bad("system_id", "0 is the broadcast id, not a system".into());
        }
        if self.component_id == 0 {
            return bad(
                "component_id",
                "0 is the broadcast id, not a component".into(),
            );
        }
        if !(100..=60_000).contains(&self.heartbeat_period_ms) {
            return bad(
                "heartbeat_period_ms",
                format!("{} is outside 100..=60000", self.heartbeat_period_ms),
            );
        }
        if self.autopilot_timeout_ms < self.heartbeat_period_ms {
            return bad(
                "autopilot_timeout_ms",
                format!(
                    "{} is shorter than one heartbeat period ({} ms)",
                    self.autopilot_timeout_ms, self.heartbeat_period_ms
                ),
            );
        }
        if self.timesync_period_ms != 0 && self.timesync_period_ms < 10 {
            return bad(
                "timesync_period_ms",
                format!(
                    "{} is below 10 (0 turns TIMESYNC off)",
                    self.timesync_period_ms
                ),
            );
        }
        if self.time_base == TimeBase::Autopilot && self.timesync_period_ms == 0 {
            return bad(
                "timesync_period_ms",
                "0 with time_base = \"autopilot\": the offset would never be measured".into(),
            );
        }
        if self.timesync_max_rtt_ms == 0 {
            return bad("timesync_max_rtt_ms", "0 would reject every answer".into());
        }
        if !(self.reset_jump_m > 0.0) || !self.reset_jump_m.is_finite() {
            return bad(
                "reset_jump_m",
                format!("{} is not a positive distance", self.reset_jump_m),
            );
        }
        if self.degenerate_quality_penalty > 99 {
            return bad(
                "degenerate_quality_penalty",
                format!("{} is above 99", self.degenerate_quality_penalty),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_read_from_an_empty_table() {
        let config: MavlinkServiceConfig = toml::from_str("").unwrap();
        assert_eq!(config, MavlinkServiceConfig::default());
        config.validate().unwrap();
    }

    #[test]
    fn unknown_fields_are_refused() {
        assert!(toml::from_str::<MavlinkServiceConfig>("adress = \"udpin:0.0.0.0:1\"").is_err());
    }

    #[test]
    fn each_error_names_its_field() {
        type Spoil = fn(&mut MavlinkServiceConfig);
        let cases: [(&str, Spoil); 7] = [
            ("address", |c| c.address = "tcp://localhost".into()),
            ("system_id", |c| c.system_id = 0),
            ("component_id", |c| c.component_id = 0),
            ("heartbeat_period_ms", |c| c.heartbeat_period_ms = 5),
            ("autopilot_timeout_ms", |c| c.autopilot_timeout_ms = 10),
            ("reset_jump_m", |c| c.reset_jump_m = f64::NAN),
            ("degenerate_quality_penalty", |c| {
                c.degenerate_quality_penalty = 100
            }),
        ];
        for (field, spoil) in cases {
            let mut config = MavlinkServiceConfig::default();
            spoil(&mut config);
            match config.validate() {
                Err(MavlinkError::Config { field: named, .. }) => assert_eq!(named, field),
                other => panic!("{field}: expected a config error, got {other:?}"),
            }
        }
        let autopilot_without_sync = MavlinkServiceConfig {
            time_base: TimeBase::Autopilot,
            timesync_period_ms: 0,
            ..Default::default()
        };
        assert!(matches!(
            autopilot_without_sync.validate(),
            Err(MavlinkError::Config {
                field: "timesync_period_ms",
                ..
            })
        ));
    }

    #[test]
    fn time_base_reads_in_snake_case() {
        let config: MavlinkServiceConfig = toml::from_str("time_base = \"autopilot\"").unwrap();
        assert_eq!(config.time_base, TimeBase::Autopilot);
    }
}
