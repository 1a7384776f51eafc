//! IMU normalisation: raw driver units -> SI (`sensor/imu` -> `imu`).

use core::f64::consts::PI;

use aeos_types::{AccelUnit, GyroUnit, Imu, Message, RawImu, Trace, STANDARD_GRAVITY_M_S2};

use crate::IngestError;

/// Radians in one degree.
pub const RADIANS_PER_DEGREE: f64 = PI / 180.0;

const TOPIC: &str = RawImu::TOPIC;
const ACCEL_FIELDS: [&str; 3] = ["accel[0]", "accel[1]", "accel[2]"];
const GYRO_FIELDS: [&str; 3] = ["gyro[0]", "gyro[1]", "gyro[2]"];

/// Converts raw IMU samples to SI units and checks that their times increase.
#[derive(Debug)]
pub struct ImuNormaliser {
    clock: aeos_types::StampGate,
}

impl Default for ImuNormaliser {
    fn default() -> Self {
        Self {
            clock: aeos_types::StampGate::new(true),
        }
    }
}

impl ImuNormaliser {
    pub fn new() -> Self {
        Self::default()
    }

    /// Writes `raw` in m/s^2 and rad/s into every field of `out`. On error `out` and the
    /// normaliser are unchanged, except that a stamp far from the clock is remembered as a
    /// suspect (three consistent ones are a real jump).
    pub fn normalise(&mut self, raw: &RawImu, out: &mut Imu) -> Result<(), IngestError> {
        let mut clock = self.clock;
        if let Err(e) = crate::error::gate(&mut clock, TOPIC, raw.time_ns) {
            if matches!(e, IngestError::FarFromClock { .. }) {
                self.clock = clock;
            }
            return Err(e);
        }
        let accel_scale = match raw.accel_unit {
            u if u == AccelUnit::MetersPerSecond2 as u32 => 1.0,
            u if u == AccelUnit::StandardGravity as u32 => STANDARD_GRAVITY_M_S2,
            value => {
                return Err(IngestError::UnknownUnit {
                    topic: TOPIC,
                    field: "accel_unit",
                    value,
                })
            }
        };
        let gyro_scale = match raw.gyro_unit {
            u if u == GyroUnit::RadiansPerSecond as u32 => 1.0,
            u if u == GyroUnit::DegreesPerSecond as u32 => RADIANS_PER_DEGREE,
            value => {
                return Err(IngestError::UnknownUnit {
                    topic: TOPIC,
                    field: "gyro_unit",
                    value,
                })
            }
        };
        let accel = raw.accel.map(|a| a * accel_scale);
        let gyro = raw.gyro.map(|w| w * gyro_scale);
        check_finite(&accel, &ACCEL_FIELDS, raw.time_ns)?;
        check_finite(&gyro, &GYRO_FIELDS, raw.time_ns)?;

        *out = Imu {
            trace: Trace::derived(&raw.trace, raw.trace.seq),
            time_ns: raw.time_ns,
            accel,
            gyro,
        };
        self.clock = clock;
        Ok(())
    }
}

fn check_finite(
    values: &[f64; 3],
    fields: &[&'static str; 3],
    time_ns: u64,
) -> Result<(), IngestError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(axis) => Err(IngestError::NonFinite {
            topic: TOPIC,
            field: fields[axis],
            time_ns,
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use aeos_types::{Stage, STAGE_COUNT};

    use super::*;

    fn raw(time_ns: u64, accel: [f64; 3], gyro: [f64; 3]) -> RawImu {
        let mut stamps_ns = [0; STAGE_COUNT];
        stamps_ns[Stage::Source as usize] = 777;
        RawImu {
            trace: Trace {
                origin_time_ns: time_ns,
                seq: 42,
                stamps_ns,
            },
            time_ns,
            accel,
            gyro,
            accel_unit: AccelUnit::MetersPerSecond2 as u32,
            gyro_unit: GyroUnit::RadiansPerSecond as u32,
        }
    }

    fn garbage() -> Imu {
        Imu {
            trace: Trace {
                origin_time_ns: 1,
                seq: 2,
                stamps_ns: [3; STAGE_COUNT],
            },
            time_ns: 4,
            accel: [5.0; 3],
            gyro: [6.0; 3],
        }
    }

    #[test]
    fn standard_gravity_and_degrees_are_converted_exactly() {
        let mut sample = raw(10, [1.0, -0.5, 2.0], [180.0, -90.0, 1.0]);
        sample.accel_unit = AccelUnit::StandardGravity as u32;
        sample.gyro_unit = GyroUnit::DegreesPerSecond as u32;
        let mut out = garbage();
        ImuNormaliser::new()
            .normalise(&sample, &mut out)
            .expect("valid sample");
        assert_eq!(out.accel, [9.80665, -4.903325, 19.6133]);
        assert_eq!(out.gyro, [PI, -PI / 2.0, PI / 180.0]);
        assert_eq!(
            out,
            Imu {
                trace: sample.trace,
                time_ns: 10,
                accel: out.accel,
                gyro: out.gyro,
            },
            "every field written, trace carried over"
        );
    }

    #[test]
    fn si_units_pass_through_unchanged() {
        let sample = raw(10, [0.1, 0.2, 9.81], [0.01, -0.02, 0.03]);
        let mut out = garbage();
        ImuNormaliser::new()
            .normalise(&sample, &mut out)
            .expect("valid sample");
        assert_eq!(out.accel, sample.accel);
        assert_eq!(out.gyro, sample.gyro);
    }

    #[test]
    fn non_finite_values_are_rejected_naming_the_field() {
        let mut normaliser = ImuNormaliser::new();
        let mut out = garbage();
        let error = normaliser
            .normalise(&raw(10, [0.0; 3], [0.0, f64::NAN, 0.0]), &mut out)
            .expect_err("NaN gyro");
        assert!(matches!(
            error,
            IngestError::NonFinite {
                field: "gyro[1]",
                time_ns: 10,
                ..
            }
        ));
        let message = error.to_string();
        assert!(
            message.contains("sensor/imu") && message.contains("gyro[1]"),
            "{message}"
        );
        assert_eq!(out, garbage(), "output untouched on error");

        let error = normaliser
            .normalise(&raw(11, [0.0, 0.0, f64::INFINITY], [0.0; 3]), &mut out)
            .expect_err("infinite accel");
        assert!(error.to_string().contains("accel[2]"), "{error}");

        // A finite reading that overflows when converted is caught too.
        let mut huge = raw(12, [f64::MAX, 0.0, 0.0], [0.0; 3]);
        huge.accel_unit = AccelUnit::StandardGravity as u32;
        let error = normaliser.normalise(&huge, &mut out).expect_err("overflow");
        assert!(error.to_string().contains("accel[0]"), "{error}");
    }

    #[test]
    fn backwards_and_repeated_times_are_rejected_with_both_times() {
        let mut normaliser = ImuNormaliser::new();
        let mut out = garbage();
        normaliser
            .normalise(&raw(5_000, [0.0; 3], [0.0; 3]), &mut out)
            .expect("first sample");
        for got in [4_999, 5_000] {
            let error = normaliser
                .normalise(&raw(got, [0.0; 3], [0.0; 3]), &mut out)
                .expect_err("not after previous");
            let message = error.to_string();
            assert!(
                message.contains("sensor/imu")
                    && message.contains("5000")
                    && message.contains(&got.to_string()),
                "{message}"
            );
        }
        assert_eq!(
            out.time_ns, 5_000,
            "rejected samples leave the output alone"
        );
        normaliser
            .normalise(&raw(5_001, [0.0; 3], [0.0; 3]), &mut out)
            .expect("the stream continues after a rejected sample");
    }

    #[test]
    fn unknown_units_are_rejected() {
        let mut sample = raw(1, [0.0; 3], [0.0; 3]);
        sample.gyro_unit = 7;
        let error = ImuNormaliser::new()
            .normalise(&sample, &mut garbage())
            .expect_err("unknown unit");
        assert!(matches!(
            error,
            IngestError::UnknownUnit {
                field: "gyro_unit",
                value: 7,
                ..
            }
        ));
        assert!(error.to_string().contains("gyro_unit"), "{error}");
    }
}
