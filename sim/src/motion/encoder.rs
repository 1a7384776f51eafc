//! Rotor encoder synthesis: the absolute rotor angle quantised to ticks.

use std::f64::consts::TAU;

/// Ticks per revolution of the default encoder: a 12-bit absolute magnetic encoder
/// (AS5600 / AS5048-class, as on small gimbal motors), 4096 positions per turn, a resolution
/// of 0.088° = 1.53 mrad.
pub const DEFAULT_TICKS_PER_REV: u32 = 4096;

/// An absolute rotary encoder. Ticks count counter-clockwise about the rotor axis from the
/// rotor's zero angle; `ticks` and `sensor/encoder`'s reader use the same convention
/// (`angle = ticks / ticks_per_rev · 2π`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EncoderSynth {
    ticks_per_rev: u32,
}

impl Default for EncoderSynth {
    fn default() -> Self {
        Self::new(DEFAULT_TICKS_PER_REV)
    }
}

impl EncoderSynth {
    /// Panics if `ticks_per_rev` is zero.
    pub fn new(ticks_per_rev: u32) -> Self {
        assert!(
            ticks_per_rev > 0,
            "an encoder needs at least one tick per revolution"
        );
        Self { ticks_per_rev }
    }

    pub fn ticks_per_rev(&self) -> u32 {
        self.ticks_per_rev
    }

    /// One tick in radians.
    pub fn resolution(&self) -> f64 {
        TAU / f64::from(self.ticks_per_rev)
    }

    /// The reading for an (unwrapped) angle: the nearest tick, wrapped to
    /// `[0, ticks_per_rev)`. The quantisation error is at most half a tick. A non-finite
    /// angle reads 0.
    pub fn ticks(&self, angle: f64) -> u32 {
        if !angle.is_finite() {
            return 0;
        }
        let n = u64::from(self.ticks_per_rev);
        let t = (angle.rem_euclid(TAU) / TAU * n as f64).round() as u64;
        (t % n) as u32
    }

    /// The angle of a reading, in `[0, 2π)`.
    pub fn angle(&self, ticks: u32) -> f64 {
        f64::from(ticks % self.ticks_per_rev) * self.resolution()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::trajectory::wrap_pi;
    use crate::SimRng;

    #[test]
    fn quantisation_error_is_at_most_half_a_tick() {
        for &tpr in &[DEFAULT_TICKS_PER_REV, 1000, 7, 1 << 20] {
            let enc = EncoderSynth::new(tpr);
            let half = 0.5 * enc.resolution();
            let mut rng = SimRng::new(u64::from(tpr));
            let mut worst = 0.0f64;
            let specials = [
                0.0,
                -0.0,
                TAU,
                -TAU,
                1e-17,
                -1e-17,
                TAU - 1e-15,
                1000.0 * TAU,
                -3.5,
            ];
            for k in 0..100_000 {
                let angle = if k < specials.len() {
                    specials[k]
                } else {
                    rng.range(-500.0, 500.0)
                };
                let t = enc.ticks(angle);
                assert!(t < tpr, "{angle} -> {t} of {tpr}");
                let err = wrap_pi(enc.angle(t) - angle).abs();
                worst = worst.max(err);
                assert!(
                    err <= half * (1.0 + 1e-9) + 1e-12,
                    "{angle}: error {err} > {half}"
                );
            }
            eprintln!(
                "{tpr} ticks/rev: worst quantisation error {worst:.3e} rad, half tick {half:.3e}"
            );
        }
        assert_eq!(EncoderSynth::default().ticks(f64::NAN), 0);
        assert_eq!(EncoderSynth::default().ticks(std::f64::consts::PI), 2048);
    }
}
