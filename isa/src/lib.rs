//! Which instruction set the SIMD kernels may run with, as a token that only run-time
//! detection creates.
//!
//! A kernel compiled with `#[target_feature(enable = ...)]` is undefined behaviour on a
//! processor without those features, so calling one is `unsafe`. Each SIMD site takes an
//! [`Isa`] and dispatches on its [`level`](Isa::level): an [`Isa`] holds a level only if
//! this processor has every feature of that level (and of the levels below it), so the
//! dispatch's `unsafe` calls are sound whatever safe code the caller writes.
//!
//! ```
//! use aeos_isa::{Isa, Level};
//!
//! let lanes_of_f32 = match Isa::detect().level() {
//!     Level::Baseline => 4,
//!     #[cfg(target_arch = "x86_64")]
//!     Level::Avx2Fma => 8,
//!     #[cfg(target_arch = "x86_64")]
//!     Level::Avx512 | Level::Avx512Vnni => 16,
//! };
//! assert!(lanes_of_f32 >= 4);
//! ```
//!
//! The fields are private and there is no other constructor, so a level cannot be named
//! into a token (error E0451: private field):
//!
//! ```compile_fail,E0451
//! let isa = aeos_isa::Isa { level: aeos_isa::Level::Baseline };
//! ```

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

/// An instruction-set level; each includes the ones before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// The compilation target's baseline (SSE2 on x86_64).
    Baseline,
    /// AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
    /// AVX-512 F, VL, DQ and BW, with AVX2 and FMA: 16 lanes of `f32`.
    #[cfg(target_arch = "x86_64")]
    Avx512,
    /// AVX-512 VNNI (`vpdpbusd`), with everything of [`Level::Avx512`].
    #[cfg(target_arch = "x86_64")]
    Avx512Vnni,
}

impl Level {
    /// Every level, lowest first.
    const ALL: &[Level] = &[
        Level::Baseline,
        #[cfg(target_arch = "x86_64")]
        Level::Avx2Fma,
        #[cfg(target_arch = "x86_64")]
        Level::Avx512,
        #[cfg(target_arch = "x86_64")]
        Level::Avx512Vnni,
    ];
}

/// Proof that this processor runs the instructions of [`Isa::level`] and of every level
/// below it. Created only by [`Isa::detect`], [`Isa::baseline`] and
/// [`Isa::all_available`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Isa {
    level: Level,
}

impl Isa {
    /// The highest level this processor has (std caches the detection).
    #[inline]
    pub fn detect() -> Isa {
        Isa {
            level: detected_level(),
        }
    }

    /// The baseline, which every processor of the compilation target runs.
    #[inline]
    pub const fn baseline() -> Isa {
        Isa {
            level: Level::Baseline,
        }
    }

    /// Every level this processor has, baseline first: for tests that run a kernel on
    /// each instruction set.
    pub fn all_available() -> Vec<Isa> {
        let highest = detected_level();
        Level::ALL
            .iter()
            .filter(|&&level| level <= highest)
            .map(|&level| Isa { level })
            .collect()
    }

    /// The level this processor is known to have.
    #[inline]
    pub const fn level(self) -> Level {
        self.level
    }
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn detected_level() -> Level {
    use std::arch::is_x86_feature_detected as has;
    if !(has!("avx2") && has!("fma")) {
        return Level::Baseline;
    }
    if !(has!("avx512f") && has!("avx512vl") && has!("avx512dq") && has!("avx512bw")) {
        return Level::Avx2Fma;
    }
    if !has!("avx512vnni") {
        return Level::Avx512;
    }
    Level::Avx512Vnni
}

#[cfg(not(target_arch = "x86_64"))]
#[inline]
fn detected_level() -> Level {
    Level::Baseline
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_available_runs_from_the_baseline_up_to_the_detected_level() {
        let all = Isa::all_available();
        assert_eq!(all.first(), Some(&Isa::baseline()));
        assert_eq!(all.last(), Some(&Isa::detect()));
        assert!(all.windows(2).all(|pair| pair[0].level() < pair[1].level()));
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn a_level_is_detected_only_with_all_its_features() {
        use std::arch::is_x86_feature_detected as has;
        for isa in Isa::all_available() {
            let features: &[bool] = match isa.level() {
                Level::Baseline => &[],
                Level::Avx2Fma => &[has!("avx2"), has!("fma")],
                Level::Avx512 => &[
                    has!("avx512f"),
                    has!("avx512vl"),
                    has!("avx512dq"),
                    has!("avx512bw"),
                ],
                Level::Avx512Vnni => &[has!("avx512vnni")],
            };
            assert!(features.iter().all(|&f| f), "{isa:?}");
        }
    }
}
