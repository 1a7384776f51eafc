//! Configuration of the ingest stage.

use serde::{Deserialize, Serialize};

use crate::IngestError;

/// Largest accepted `encoder_ring` (24 MiB of samples).
pub const ENCODER_RING_MAX: usize = 1 << 20;
/// Largest accepted `max_pending_scans`; every pending scan holds a buffer of
/// `SCAN_MAX_POINTS` points (about 576 KB).
pub const MAX_PENDING_SCANS_MAX: usize = 64;

/// Settings of scan assembly and rotor-angle interpolation.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct IngestConfig {
    /// Length of one scan in nanoseconds of sensor time: scan `k` covers
    /// `[k * scan_period_ns, (k + 1) * scan_period_ns)`. At most `u32::MAX` (a point's
    /// offset in its scan is a `u32`). Default 100_000_000 ns (10 Hz).
    pub scan_period_ns: u64,
    /// Returns closer than this (metres) are dropped, including "no return" points at the
    /// origin. Default 0.1 m (Livox Mid-360).
    pub blind_zone_m: f32,
    /// Returns farther than this (metres) are dropped. Default 100.0 m.
    pub max_range_m: f32,
    /// Encoder samples kept for interpolating rotor angles (count, at least 2). Default 1024.
    pub encoder_ring: usize,
    /// Closed scans that may wait for encoder coverage (count, at least 1); when more are
    /// waiting the oldest is released with extrapolated angles. Default 4.
    pub max_pending_scans: usize,
    /// How far past the newest encoder sample (nanoseconds) the rotor angle is extrapolated
    /// at the last velocity before it is held. Default 20_000_000 ns.
    pub max_extrapolation_ns: u64,
    /// A scan is complete once the sensor's points reach this close to its end
    /// (nanoseconds): the sensor's longest gap between two points. Without it a scan would
    /// wait for the next scan's first packet. A point that still comes later is counted as
    /// late and dropped. Default 10_000 ns (a Mid-360 sends a point every 5 us).
    pub completion_gap_ns: u64,
}

impl Default for IngestConfig {
    fn default() -> Self {
        Self {
            scan_period_ns: 100_000_000,
            blind_zone_m: 0.1,
            max_range_m: 100.0,
            encoder_ring: 1024,
            max_pending_scans: 4,
            max_extrapolation_ns: 20_000_000,
            completion_gap_ns: 10_000,
        }
    }
}

impl IngestConfig {
    /// Checks every field against its valid range.
    pub fn validate(&self) -> Result<(), IngestError> {
        let invalid =
            |field: &'static str, reason: String| Err(IngestError::InvalidConfig { field, reason });
        if self.scan_period_ns == 0 || self.scan_period_ns > u64::from(u32::MAX) {
            return invalid(
                "scan_period_ns",
                format!(
                    "must be in 1..={} ns, got {}",
                    u32::MAX,
                    self.scan_period_ns
                ),
            );
        }
        if !(self.blind_zone_m.is_finite() && self.blind_zone_m >= 0.0) {
            return invalid(
                "blind_zone_m",
                format!("must be finite and >= 0 m, got {}", self.blind_zone_m),
            );
        }
        if !(self.max_range_m.is_finite() && self.max_range_m > self.blind_zone_m) {
            return invalid(
                "max_range_m",
                format!(
                    "must be finite and > blind_zone_m ({} m), got {}",
                    self.blind_zone_m, self.max_range_m
                ),
            );
        }
        if !(2..=ENCODER_RING_MAX).contains(&self.encoder_ring) {
            return invalid(
                "encoder_ring",
                format!(
                    "must be in 2..={ENCODER_RING_MAX}, got {}",
                    self.encoder_ring
                ),
            );
        }
        if !(1..=MAX_PENDING_SCANS_MAX).contains(&self.max_pending_scans) {
            return invalid(
                "max_pending_scans",
                format!(
                    "must be in 1..={MAX_PENDING_SCANS_MAX}, got {}",
                    self.max_pending_scans
                ),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_documented_values_and_valid() {
        let config = IngestConfig::default();
        assert_eq!(config.scan_period_ns, 100_000_000);
        assert_eq!(config.blind_zone_m, 0.1);
        assert_eq!(config.max_range_m, 100.0);
        assert_eq!(config.encoder_ring, 1024);
        assert_eq!(config.max_pending_scans, 4);
        assert_eq!(config.max_extrapolation_ns, 20_000_000);
        config.validate().expect("defaults are valid");
    }

    type Breakage = (&'static str, fn(&mut IngestConfig));

    #[test]
    fn each_invalid_field_is_named_with_its_value() {
        let cases: [Breakage; 7] = [
            ("scan_period_ns", |c| c.scan_period_ns = 0),
            ("scan_period_ns", |c| {
                c.scan_period_ns = u64::from(u32::MAX) + 1
            }),
            ("blind_zone_m", |c| c.blind_zone_m = f32::NAN),
            ("max_range_m", |c| c.max_range_m = 0.05),
            ("encoder_ring", |c| c.encoder_ring = 1),
            ("max_pending_scans", |c| c.max_pending_scans = 0),
            ("max_pending_scans", |c| c.max_pending_scans = 65),
        ];
        for (field, corrupt) in cases {
            let mut config = IngestConfig::default();
            corrupt(&mut config);
            match config.validate() {
                Err(error @ IngestError::InvalidConfig { field: named, .. }) => {
                    assert_eq!(named, field);
                    assert!(error.to_string().contains(field), "{error}");
                }
                other => panic!("{field}: expected InvalidConfig, got {other:?}"),
            }
        }
    }

    #[test]
    fn missing_fields_take_defaults_and_unknown_fields_are_rejected() {
        let config: IngestConfig =
            serde_json::from_str(r#"{"scan_period_ns": 50000000}"#).expect("parses");
        assert_eq!(
            config,
            IngestConfig {
                scan_period_ns: 50_000_000,
                ..IngestConfig::default()
            }
        );
        let unknown = serde_json::from_str::<IngestConfig>(r#"{"scan_periode_ns": 1}"#);
        assert!(unknown.is_err());
    }
}
