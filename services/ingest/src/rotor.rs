//! Rotor encoder normalisation (`sensor/encoder` -> `encoder`): ticks to an unwrapped angle
//! and a velocity, a fixed ring of recent samples, and interpolation of the angle at any
//! time.

use core::f64::consts::{PI, TAU};

use aeos_types::{Message, RawEncoder};

use crate::IngestError;

/// One normalised encoder sample: unwrapped angle (rad, continuous over turns) and velocity
/// (rad/s, finite difference to the previous sample; 0 for the first).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderSample {
    pub time_ns: u64,
    pub angle: f64,
    pub velocity: f64,
}

/// The rotor angle at a queried time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorAngle {
    /// Unwrapped angle in radians.
    pub angle: f64,
    /// The time lies outside the stored samples: the angle was held or extrapolated.
    pub extrapolated: bool,
}

/// Recent encoder samples in a fixed ring, for unwrapping and interpolation.
pub struct RotorTrack {
    /// Ring storage; grows to `capacity` once, then the oldest entry is overwritten.
    samples: Vec<EncoderSample>,
    capacity: usize,
    /// Physical index of the oldest sample.
    oldest: usize,
    /// Wrapped angle of the newest sample, in `[0, 2 pi)`.
    newest_wrapped: f64,
    /// Whole turns of the newest sample: its unwrapped angle is `turns * 2 pi + wrapped`.
    turns: i64,
    clock: aeos_types::StampGate,
}

impl RotorTrack {
    /// A track that keeps the newest `capacity` (at least 1) samples.
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            samples: Vec::with_capacity(capacity),
            capacity,
            oldest: 0,
            newest_wrapped: 0.0,
            turns: 0,
            clock: aeos_types::StampGate::new(true),
        }
    }

    /// Normalises and stores one raw sample. On error the track is unchanged.
    pub fn push(&mut self, raw: &RawEncoder) -> Result<EncoderSample, IngestError> {
        if raw.ticks_per_rev == 0 || raw.ticks >= raw.ticks_per_rev {
            return Err(IngestError::InvalidEncoder {
                time_ns: raw.time_ns,
                ticks: raw.ticks,
                ticks_per_rev: raw.ticks_per_rev,
            });
        }
        let mut clock = self.clock;
        let jumped = match crate::error::gate(&mut clock, RawEncoder::TOPIC, raw.time_ns) {
            Ok(jumped) => jumped,
            Err(e) => {
                if matches!(e, IngestError::FarFromClock { .. }) {
                    self.clock = clock;
                }
                return Err(e);
            }
        };
        if jumped {
            // A new time base: the old samples cannot be interpolated against it.
            self.samples.clear();
            self.oldest = 0;
        }
        self.clock = clock;
        let previous = self.newest();
        let wrapped = f64::from(raw.ticks) / f64::from(raw.ticks_per_rev) * TAU;
        let sample = match previous {
            None => {
                self.turns = 0;
                EncoderSample {
                    time_ns: raw.time_ns,
                    angle: wrapped,
                    velocity: 0.0,
                }
            }
            Some(previous) => {
                // Shortest way round: a step of exactly half a turn counts as forwards.
                let step = wrapped - self.newest_wrapped;
                if step > PI {
                    self.turns -= 1;
                } else if step <= -PI {
                    self.turns += 1;
                }
                let angle = self.turns as f64 * TAU + wrapped;
                let dt_s = (raw.time_ns - previous.time_ns) as f64 / 1e9;
                EncoderSample {
                    time_ns: raw.time_ns,
                    angle,
                    velocity: (angle - previous.angle) / dt_s,
                }
            }
        };
        self.newest_wrapped = wrapped;
        self.store(sample);
        Ok(sample)
    }

    fn store(&mut self, sample: EncoderSample) {
        if self.samples.len() < self.capacity {
            self.samples.push(sample);
        } else {
            self.samples[self.oldest] = sample;
            self.oldest = self.physical(1);
        }
    }

    /// Stored samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The `i`-th stored sample, oldest first (`i < len()`).
    pub fn get(&self, i: usize) -> EncoderSample {
        self.samples[self.physical(i)]
    }

    fn physical(&self, logical: usize) -> usize {
        let index = self.oldest + logical;
        if index >= self.capacity {
            index - self.capacity
        } else {
            index
        }
    }

    pub fn newest(&self) -> Option<EncoderSample> {
        self.len().checked_sub(1).map(|last| self.get(last))
    }

    pub fn newest_time_ns(&self) -> Option<u64> {
        self.newest().map(|s| s.time_ns)
    }

    /// Number of stored samples with `time_ns <= t`.
    fn samples_up_to(&self, t: u64) -> usize {
        let (mut lo, mut hi) = (0, self.len());
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.get(mid).time_ns <= t {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// The angle at `time_ns` (see [`RotorInterpolator::angle_at`]).
    pub fn angle_at(&self, time_ns: u64, max_extrapolation_ns: u64) -> Option<RotorAngle> {
        self.interpolator(max_extrapolation_ns).angle_at(time_ns)
    }

    /// An interpolator that is fastest for queries in non-decreasing time.
    pub fn interpolator(&self, max_extrapolation_ns: u64) -> RotorInterpolator<'_> {
        RotorInterpolator {
            track: self,
            max_extrapolation_ns,
            lower: None,
        }
    }
}

impl core::fmt::Debug for RotorTrack {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RotorTrack")
            .field("len", &self.len())
            .field("capacity", &self.capacity)
            .field("oldest", &(!self.is_empty()).then(|| self.get(0)))
            .field("newest", &self.newest())
            .finish()
    }
}

/// Interpolates rotor angles over a [`RotorTrack`], remembering the bracket of the last
/// query.
#[derive(Debug)]
pub struct RotorInterpolator<'a> {
    track: &'a RotorTrack,
    max_extrapolation_ns: u64,
    /// Logical index of the last sample at or before the previous query.
    lower: Option<usize>,
}

impl RotorInterpolator<'_> {
    /// Moves the bracket to the last sample at or before `time_ns` (which must not be
    /// before the first sample) and returns its logical index.
    #[inline(always)]
    fn advance_to(&mut self, time_ns: u64) -> usize {
        let track = self.track;
        let mut lower = match self.lower {
            Some(lower) if track.get(lower).time_ns <= time_ns => lower,
            _ => track.samples_up_to(time_ns) - 1,
        };
        while lower + 1 < track.len() && track.get(lower + 1).time_ns <= time_ns {
            lower += 1;
        }
        self.lower = Some(lower);
        lower
    }

    /// The two samples around `time_ns` when [`angle_at`](Self::angle_at) interpolates
    /// between them (`before.time_ns < time_ns < after.time_ns`); `None` where it holds,
    /// extrapolates or hits a sample exactly. Moves the bracket as `angle_at` does.
    #[inline(always)]
    pub(crate) fn between(&mut self, time_ns: u64) -> Option<(EncoderSample, EncoderSample)> {
        let track = self.track;
        if track.is_empty() || time_ns <= track.get(0).time_ns {
            return None;
        }
        let lower = self.advance_to(time_ns);
        let before = track.get(lower);
        (time_ns > before.time_ns && lower + 1 < track.len())
            .then(|| (before, track.get(lower + 1)))
    }

    /// The unwrapped angle at `time_ns`: exact at a sample, linear between the bracketing
    /// samples; before the first sample the first angle is held, after the newest it is
    /// extrapolated at the newest velocity for at most `max_extrapolation_ns` and then held
    /// (both flagged `extrapolated`). `None` without any sample.
    #[inline(always)]
    pub fn angle_at(&mut self, time_ns: u64) -> Option<RotorAngle> {
        let track = self.track;
        if track.is_empty() {
            return None;
        }
        let first = track.get(0);
        if time_ns < first.time_ns {
            return Some(RotorAngle {
                angle: first.angle,
                extrapolated: true,
            });
        }
        let lower = self.advance_to(time_ns);
        let before = track.get(lower);
        if time_ns == before.time_ns {
            return Some(RotorAngle {
                angle: before.angle,
                extrapolated: false,
            });
        }
        if lower + 1 < track.len() {
            let after = track.get(lower + 1);
            let fraction =
                (time_ns - before.time_ns) as f64 / (after.time_ns - before.time_ns) as f64;
            return Some(RotorAngle {
                angle: before.angle + (after.angle - before.angle) * fraction,
                extrapolated: false,
            });
        }
        let ahead_ns = (time_ns - before.time_ns).min(self.max_extrapolation_ns);
        Some(RotorAngle {
            angle: before.angle + before.velocity * (ahead_ns as f64 / 1e9),
            extrapolated: true,
        })
    }
}

/// `angle` wrapped to `[0, 2 pi)` as `f32`: wrapped in `f64` first, and a value that rounds
/// up to `2 pi` in `f32` becomes 0.
#[inline(always)]
pub fn wrap_angle(angle: f64) -> f32 {
    let wrapped = rem_tau(angle) as f32;
    // Also maps -0.0 and NaN to +0.0.
    if wrapped > 0.0 && wrapped < core::f32::consts::TAU {
        wrapped
    } else {
        0.0
    }
}

/// `angle.rem_euclid(TAU)`, bit for bit, without the slow `fmod` for the usual
/// non-negative angle: with the right quotient `k`, `angle - k TAU` is exactly
/// representable (as `fmod`'s result always is), so one fused multiply-add gives it exactly.
#[inline(always)]
fn rem_tau(angle: f64) -> f64 {
    if !(0.0..1e15).contains(&angle) {
        return angle.rem_euclid(TAU);
    }
    // Truncation is the floor here; the quotient may still be one off at a multiple. The
    // quotient is below 2^48, so the signed conversion (one instruction) is exact.
    let mut k = (angle / TAU) as i64 as f64;
    let mut r = (-k).mul_add(TAU, angle);
    if r < 0.0 {
        k -= 1.0;
        r = (-k).mul_add(TAU, angle);
    } else if r >= TAU {
        k += 1.0;
        r = (-k).mul_add(TAU, angle);
    }
    r
}

#[cfg(test)]
mod tests {
    use aeos_types::Trace;
    use bytemuck::Zeroable;
    use proptest::prelude::*;

    use super::*;

    const TICKS: u32 = 1 << 20;

    fn raw(time_ns: u64, ticks: u32, ticks_per_rev: u32) -> RawEncoder {
        RawEncoder {
            trace: Trace::zeroed(),
            time_ns,
            ticks,
            ticks_per_rev,
        }
    }

    fn push_all(track: &mut RotorTrack, samples: &[(u64, u32)]) -> Vec<EncoderSample> {
        samples
            .iter()
            .map(|&(t, ticks)| track.push(&raw(t, ticks, TICKS)).expect("valid sample"))
            .collect()
    }

    #[test]
    fn a_jump_of_the_time_base_starts_the_track_afresh() {
        const S: u64 = 1_000_000_000;
        let mut track = RotorTrack::new(8);
        push_all(&mut track, &[(S, 0), (S + 1000, TICKS / 8)]);
        // One stamp far off is refused alone; three consistent ones are a new time base.
        for k in 0..2 {
            let e = track
                .push(&raw(100 * S + k, TICKS / 4, TICKS))
                .expect_err("suspect");
            assert!(matches!(e, IngestError::FarFromClock { .. }), "{e}");
        }
        let first = track
            .push(&raw(100 * S + 2, TICKS / 4, TICKS))
            .expect("jump followed");
        assert_eq!(first.velocity, 0.0, "no velocity across the jump");
        assert_eq!(track.newest_time_ns(), Some(100 * S + 2));
    }

    #[test]
    fn ticks_map_to_angles_in_a_turn() {
        let mut track = RotorTrack::new(8);
        let s = push_all(&mut track, &[(1, 0), (2, TICKS / 4), (3, TICKS / 2)]);
        assert_eq!(s[0].angle, 0.0);
        assert_eq!(s[1].angle, PI / 2.0);
        assert_eq!(s[2].angle, PI);
    }

    #[test]
    fn unwrapping_forwards_across_the_seam_is_continuous() {
        let mut track = RotorTrack::new(8);
        let step = TICKS / 16;
        let ticks = [TICKS - 2 * step, TICKS - step, 0, step, 2 * step];
        let samples: Vec<_> = ticks
            .iter()
            .enumerate()
            .map(|(i, &t)| track.push(&raw(i as u64 + 1, t, TICKS)).expect("valid"))
            .collect();
        let turn_16th = TAU / 16.0;
        for pair in samples.windows(2) {
            assert!(
                (pair[1].angle - pair[0].angle - turn_16th).abs() < 1e-12,
                "{pair:?}"
            );
        }
        assert!((samples[4].angle - (TAU + 2.0 * turn_16th)).abs() < 1e-12);
    }

    #[test]
    fn unwrapping_backwards_across_the_seam_is_continuous() {
        let mut track = RotorTrack::new(8);
        let step = TICKS / 16;
        let ticks = [2 * step, step, 0, TICKS - step, TICKS - 2 * step];
        let samples: Vec<_> = ticks
            .iter()
            .enumerate()
            .map(|(i, &t)| track.push(&raw(i as u64 + 1, t, TICKS)).expect("valid"))
            .collect();
        for pair in samples.windows(2) {
            assert!(
                (pair[0].angle - pair[1].angle - TAU / 16.0).abs() < 1e-12,
                "{pair:?}"
            );
        }
        assert!((samples[4].angle - (-2.0 * TAU / 16.0)).abs() < 1e-12);
    }

    #[test]
    fn velocity_is_the_finite_difference_and_zero_first() {
        let mut track = RotorTrack::new(8);
        // A quarter turn in 0.25 s forwards, then an eighth turn back in 0.5 s.
        let s = push_all(
            &mut track,
            &[
                (1_000_000_000, 0),
                (1_250_000_000, TICKS / 4),
                (1_750_000_000, TICKS / 8),
            ],
        );
        assert_eq!(s[0].velocity, 0.0);
        assert!((s[1].velocity - TAU).abs() < 1e-12, "{}", s[1].velocity);
        assert!(
            (s[2].velocity + TAU / 4.0).abs() < 1e-12,
            "{}",
            s[2].velocity
        );

        // Across the seam, forwards then backwards: a quarter turn in 0.25 s each way.
        let s = push_all(
            &mut track,
            &[
                (2_000_000_000, TICKS - TICKS / 8),
                (2_250_000_000, TICKS / 8),
                (2_500_000_000, TICKS - TICKS / 8),
            ],
        );
        assert!((s[1].velocity - TAU).abs() < 1e-9, "{}", s[1].velocity);
        assert!((s[2].velocity + TAU).abs() < 1e-9, "{}", s[2].velocity);
    }

    #[test]
    fn invalid_ticks_and_times_are_rejected_and_leave_the_track_alone() {
        let mut track = RotorTrack::new(8);
        push_all(&mut track, &[(100, 5)]);
        for bad in [raw(200, 10, 10), raw(200, 0, 0), raw(200, 11, 10)] {
            let error = track.push(&bad).expect_err("invalid ticks");
            let message = error.to_string();
            assert!(
                message.contains(&bad.ticks.to_string())
                    && message.contains(&bad.ticks_per_rev.to_string())
                    && message.contains("200"),
                "{message}"
            );
        }
        for time_ns in [99, 100] {
            let error = track.push(&raw(time_ns, 5, TICKS)).expect_err("not after");
            assert!(matches!(
                error,
                IngestError::OutOfOrder {
                    topic: "sensor/encoder",
                    previous_ns: 100,
                    ..
                }
            ));
            assert!(error.to_string().contains("100"), "{error}");
        }
        assert_eq!(track.len(), 1);
    }

    #[test]
    fn interpolation_is_exact_at_samples_and_linear_between() {
        let mut track = RotorTrack::new(8);
        let s = push_all(
            &mut track,
            &[(1_000, 0), (2_000, TICKS / 4), (4_000, TICKS / 2)],
        );
        for sample in &s {
            assert_eq!(
                track.angle_at(sample.time_ns, 0),
                Some(RotorAngle {
                    angle: sample.angle,
                    extrapolated: false
                })
            );
        }
        let angle = |t| track.angle_at(t, 0).expect("samples").angle;
        assert!((angle(1_500) - PI / 4.0).abs() < 1e-12);
        assert!((angle(1_250) - PI / 8.0).abs() < 1e-12);
        assert!((angle(3_000) - 3.0 * PI / 4.0).abs() < 1e-12);
    }

    #[test]
    fn outside_the_samples_the_angle_is_held_or_extrapolated_and_flagged() {
        let mut track = RotorTrack::new(8);
        assert_eq!(track.angle_at(5, 10), None);
        // 2 pi rad/s: a quarter turn in 0.25 s.
        let s = push_all(
            &mut track,
            &[(1_000_000_000, 0), (1_250_000_000, TICKS / 4)],
        );
        let before = track.angle_at(0, 0).expect("samples");
        assert_eq!(
            before,
            RotorAngle {
                angle: s[0].angle,
                extrapolated: true
            }
        );

        let max_extrapolation_ns = 20_000_000;
        let ahead = track
            .angle_at(1_260_000_000, max_extrapolation_ns)
            .expect("samples");
        assert!(ahead.extrapolated);
        assert!((ahead.angle - (PI / 2.0 + TAU * 0.01)).abs() < 1e-12);
        let far = track
            .angle_at(2_000_000_000, max_extrapolation_ns)
            .expect("samples");
        assert!(far.extrapolated);
        assert!(
            (far.angle - (PI / 2.0 + TAU * 0.02)).abs() < 1e-12,
            "held after the limit"
        );
    }

    #[test]
    fn the_ring_keeps_the_newest_samples() {
        let mut track = RotorTrack::new(3);
        let s = push_all(&mut track, &[(1, 0), (2, 10), (3, 20), (4, 30), (5, 40)]);
        assert_eq!(track.len(), 3);
        assert_eq!(track.get(0), s[2]);
        assert_eq!(track.newest(), Some(s[4]));
        assert!(track.angle_at(2, 0).expect("samples").extrapolated);
        assert!((track.angle_at(4, 0).expect("samples").angle - s[3].angle).abs() == 0.0);
    }

    #[test]
    fn a_sequential_interpolator_agrees_with_fresh_queries() {
        let mut track = RotorTrack::new(16);
        push_all(
            &mut track,
            &[(100, 0), (200, 1000), (300, 3000), (400, 2000)],
        );
        let mut interpolator = track.interpolator(50);
        for t in [50, 100, 150, 150, 250, 399, 400, 420, 500, 120, 330] {
            assert_eq!(interpolator.angle_at(t), track.angle_at(t, 50), "t = {t}");
        }
    }

    #[test]
    fn wrapping_lands_in_zero_to_two_pi() {
        assert_eq!(wrap_angle(0.0), 0.0);
        assert_eq!(wrap_angle(TAU), 0.0);
        assert_eq!(wrap_angle(-PI / 2.0), (1.5 * PI) as f32);
        assert_eq!(wrap_angle(5.0 * TAU + 1.0), 1.0);
        // Rounds up to 2 pi in f32 (and rem_euclid of a tiny negative is 2 pi in f64).
        assert_eq!(wrap_angle(TAU - 1e-9), 0.0);
        assert_eq!(wrap_angle(-1e-18), 0.0);
        assert_eq!(wrap_angle(-0.0).to_bits(), 0.0f32.to_bits());
    }

    proptest! {
        #[test]
        fn rem_tau_equals_rem_euclid_bit_for_bit(
            turns in 0u64..200_000,
            offset_ulps in -4i64..4,
            fraction in 0.0f64..1.0,
        ) {
            // Near multiples of 2 pi, where the quotient is one off, and between them.
            let at_multiple = turns as f64 * TAU;
            let near = f64::from_bits((at_multiple.to_bits() as i64 + offset_ulps).max(0) as u64);
            for angle in [near, at_multiple + fraction * TAU] {
                prop_assert_eq!(rem_tau(angle).to_bits(), angle.rem_euclid(TAU).to_bits(), "{}", angle);
            }
        }

        #[test]
        fn wrapped_angles_are_in_range(angle in -1e6f64..1e6) {
            let wrapped = wrap_angle(angle);
            prop_assert!((0.0..core::f32::consts::TAU).contains(&wrapped));
            let error = (f64::from(wrapped) - angle).rem_euclid(TAU);
            prop_assert!(error.min(TAU - error) < 1e-6);
        }

        #[test]
        fn interpolation_is_exact_at_samples_and_bounded_between(
            steps in prop::collection::vec((1u64..1_000_000, 0u32..TICKS), 2..40),
            fractions in prop::collection::vec(0.0f64..1.0, 1..20),
        ) {
            let mut track = RotorTrack::new(64);
            let mut time_ns = 0;
            let mut samples = Vec::new();
            for (dt, ticks) in steps {
                time_ns += dt;
                samples.push(track.push(&raw(time_ns, ticks, TICKS)).expect("valid"));
            }
            for s in &samples {
                prop_assert_eq!(track.angle_at(s.time_ns, 0).map(|a| a.angle), Some(s.angle));
            }
            for pair in samples.windows(2) {
                for &fraction in &fractions {
                    let t = pair[0].time_ns
                        + ((pair[1].time_ns - pair[0].time_ns) as f64 * fraction) as u64;
                    let a = track.angle_at(t, 0).expect("samples");
                    let (lo, hi) = (pair[0].angle.min(pair[1].angle), pair[0].angle.max(pair[1].angle));
                    prop_assert!(!a.extrapolated);
                    prop_assert!(a.angle >= lo - 1e-12 && a.angle <= hi + 1e-12);
                }
            }
        }
    }
}
