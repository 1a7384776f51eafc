//! Which instruction set the per-point and per-pixel loops are compiled for.
//!
//! Each hot loop is written once, as plain branch-free Rust in an `#[inline(always)]` body,
//! and instantiated twice: for the baseline target and, on x86_64, inside a
//! `#[target_feature(enable = "avx2,fma")]` function, where LLVM vectorises it 8 lanes wide
//! instead of 4, and one with AVX-512 as well (16 lanes). Rust never contracts `a * b + c` into a fused multiply-add, and every
//! operation used (add, mul, div, sqrt, min, max, compare, convert) is correctly rounded
//! in both, so the two instantiations give bit-identical results (tests check it).

/// The instruction set a kernel runs with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Isa {
    /// The compilation target's baseline (SSE2 on x86_64).
    Baseline,
    /// AVX2 and FMA, detected at run time.
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
    /// AVX-512 (F, VL, DQ, BW) with AVX2 and FMA, detected at run time: 16 lanes.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    /// The best instruction set of this CPU (the detection is cached by std).
    #[inline]
    pub(crate) fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let avx2_fma = has!("avx2") && has!("fma");
            if avx2_fma
                && has!("avx512f")
                && has!("avx512vl")
                && has!("avx512dq")
                && has!("avx512bw")
            {
                return Isa::Avx512;
            }
            if avx2_fma {
                return Isa::Avx2Fma;
            }
        }
        Isa::Baseline
    }

    /// Every instruction set this CPU can run, baseline first (for tests).
    #[cfg(test)]
    pub(crate) fn all_available() -> Vec<Isa> {
        let mut all = vec![Isa::Baseline];
        #[cfg(target_arch = "x86_64")]
        {
            if Isa::detect() != Isa::Baseline {
                all.push(Isa::Avx2Fma);
            }
            if Isa::detect() == Isa::Avx512 {
                all.push(Isa::Avx512);
            }
        }
        all
    }
}

/// Defines `fn $name(isa: Isa, args...) -> ret` running `$body` compiled for `isa`.
/// `$body` must be safe code; each instantiation for extra instruction sets is only called
/// for its [`Isa`], which [`Isa::detect`] returns only when the CPU has them.
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident$(<$($lt:lifetime),*>)?($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?
        $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name$(<$($lt),*>)?(isa: $crate::simd::Isa, $($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn body$(<$($lt),*>)?($($arg: $ty),*) $(-> $ret)? $body

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            fn avx2_fma$(<$($lt),*>)?($($arg: $ty),*) $(-> $ret)? {
                body($($arg),*)
            }

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512dq,avx512bw")]
            fn avx512$(<$($lt),*>)?($($arg: $ty),*) $(-> $ret)? {
                body($($arg),*)
            }

            match isa {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `Isa::Avx2Fma` comes from `Isa::detect`, which checked that this
                // CPU has AVX2 and FMA.
                $crate::simd::Isa::Avx2Fma => unsafe { avx2_fma($($arg),*) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `Isa::Avx512` comes from `Isa::detect`, which checked that this
                // CPU has AVX-512 F, VL, DQ and BW, AVX2 and FMA.
                $crate::simd::Isa::Avx512 => unsafe { avx512($($arg),*) },
                $crate::simd::Isa::Baseline => body($($arg),*),
            }
        }
    };
}

pub(crate) use multiversion;
