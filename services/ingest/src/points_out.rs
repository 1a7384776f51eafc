//! A closed scan's points written out with their rotor angles: one angle per point,
//! interpolated from the encoder and wrapped to `[0, 2 pi)`.
//!
//! The AVX2 path takes the points between two encoder samples four at a time, with the
//! scalar path's operations lane by lane (the same division, product, sum and fused
//! multiply-add, each exactly rounded), so it writes the same bits; every other point
//! (held, extrapolated, on a sample) goes through the scalar path.

use aeos_types::{scan_flags, ScanPoint};

use crate::assembler::StagedPoint;
use crate::rotor::{wrap_angle, RotorInterpolator};

/// A scan's staged points and where they go.
pub(crate) struct PointsOut<'a> {
    pub staged: &'a [StagedPoint],
    pub start_time_ns: u64,
    pub out: &'a mut [ScanPoint],
}

#[inline(always)]
fn scan_point(staged: &StagedPoint, rotor_angle: f32) -> ScanPoint {
    ScanPoint {
        x: staged.x,
        y: staged.y,
        z: staged.z,
        intensity: staged.intensity,
        offset_ns: staged.offset_ns,
        rotor_angle,
    }
}

/// One point's wrapped angle by the scalar path, and whether it was held or extrapolated.
#[inline(always)]
fn scalar_angle(interpolator: &mut RotorInterpolator<'_>, time_ns: u64) -> (f32, bool) {
    match interpolator.angle_at(time_ns) {
        Some(angle) => (wrap_angle(angle.angle), angle.extrapolated),
        None => (0.0, false),
    }
}

impl PointsOut<'_> {
    /// Writes every point with its rotor angle; returns `ROTOR_EXTRAPOLATED` if any angle
    /// was held or extrapolated.
    pub(crate) fn write(self, interpolator: &mut RotorInterpolator<'_>) -> u32 {
        let mut flags = 0;
        for (written, staged) in self.out.iter_mut().zip(self.staged) {
            let time_ns = self.start_time_ns + u64::from(staged.offset_ns);
            let (rotor_angle, extrapolated) = scalar_angle(interpolator, time_ns);
            if extrapolated {
                flags |= scan_flags::ROTOR_EXTRAPOLATED;
            }
            *written = scan_point(staged, rotor_angle);
        }
        flags
    }

    /// [`write`](Self::write) in AVX2 lanes, with the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(crate) fn write_avx2(self, interpolator: &mut RotorInterpolator<'_>) -> u32 {
        let n = self.out.len().min(self.staged.len());
        let time_of = |i: usize| self.start_time_ns + u64::from(self.staged[i].offset_ns);
        let mut flags = 0;
        let mut i = 0;
        while i < n {
            let time_ns = time_of(i);
            let Some((before, after)) = interpolator.between(time_ns) else {
                let (rotor_angle, extrapolated) = scalar_angle(interpolator, time_ns);
                if extrapolated {
                    flags |= scan_flags::ROTOR_EXTRAPOLATED;
                }
                self.out[i] = scan_point(&self.staged[i], rotor_angle);
                i += 1;
                continue;
            };
            // The points up to the next sample interpolate between these two.
            let mut end = i + 1;
            while end < n && time_of(end) < after.time_ns {
                end += 1;
            }
            let span = (after.time_ns - before.time_ns) as f64;
            let rise = after.angle - before.angle;
            while i + 4 <= end {
                let elapsed = std::array::from_fn(|lane| time_of(i + lane) - before.time_ns);
                let angles = wrapped_angles_avx2(elapsed, span, before.angle, rise);
                for (lane, angle) in angles.into_iter().enumerate() {
                    self.out[i + lane] = scan_point(&self.staged[i + lane], angle);
                }
                i += 4;
            }
            while i < end {
                let (rotor_angle, _) = scalar_angle(interpolator, time_of(i));
                self.out[i] = scan_point(&self.staged[i], rotor_angle);
                i += 1;
            }
        }
        flags
    }
}

/// `wrap_angle(start + rise * (elapsed / span))` in four lanes, where each `elapsed` is
/// below 2^63 (it is within one encoder period). Lanes whose angle the fast remainder
/// does not take fall back to the scalar `wrap_angle`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn wrapped_angles_avx2(elapsed: [u64; 4], span: f64, start: f64, rise: f64) -> [f32; 4] {
    use core::f64::consts::TAU;
    use std::arch::x86_64::*;

    // Below 2^63 the signed conversion is the unsigned one.
    let elapsed = elapsed.map(|e| e as i64 as f64);
    let mut angles = [0f64; 4];
    let mut wrapped = [0f32; 4];
    let lanes_ok;
    // SAFETY: the loads and stores read and write whole local arrays of four lanes.
    unsafe {
        let elapsed = _mm256_loadu_pd(elapsed.as_ptr());
        let fraction = _mm256_div_pd(elapsed, _mm256_set1_pd(span));
        // Not fused: the scalar path rounds the product, then the sum.
        let angle = _mm256_add_pd(
            _mm256_set1_pd(start),
            _mm256_mul_pd(_mm256_set1_pd(rise), fraction),
        );
        _mm256_storeu_pd(angles.as_mut_ptr(), angle);
        // `rem_tau`'s fast range, 0 <= angle < 1e15 (false for NaN).
        let in_range = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GE_OQ>(angle, _mm256_setzero_pd()),
            _mm256_cmp_pd::<_CMP_LT_OQ>(angle, _mm256_set1_pd(1e15)),
        );
        lanes_ok = _mm256_movemask_pd(in_range);
        let tau = _mm256_set1_pd(TAU);
        let quotient = _mm256_round_pd::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(
            _mm256_div_pd(angle, tau),
        );
        let rest = _mm256_fnmadd_pd(quotient, tau, angle);
        let below = _mm256_cmp_pd::<_CMP_LT_OQ>(rest, _mm256_setzero_pd());
        let above = _mm256_cmp_pd::<_CMP_GE_OQ>(rest, tau);
        let one = _mm256_set1_pd(1.0);
        let corrected = _mm256_add_pd(
            _mm256_sub_pd(quotient, _mm256_and_pd(below, one)),
            _mm256_and_pd(above, one),
        );
        let rest = _mm256_blendv_pd(
            rest,
            _mm256_fnmadd_pd(corrected, tau, angle),
            _mm256_or_pd(below, above),
        );
        let single = _mm256_cvtpd_ps(rest);
        let inside = _mm_and_ps(
            _mm_cmpgt_ps(single, _mm_setzero_ps()),
            _mm_cmplt_ps(single, _mm_set1_ps(core::f32::consts::TAU)),
        );
        _mm_storeu_ps(wrapped.as_mut_ptr(), _mm_and_ps(single, inside));
    }
    if lanes_ok != 0b1111 {
        for lane in 0..4 {
            if lanes_ok & (1 << lane) == 0 {
                wrapped[lane] = wrap_angle(angles[lane]);
            }
        }
    }
    wrapped
}
