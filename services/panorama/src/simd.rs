//! Which instruction set the per-point and per-pixel loops are compiled for.
//!
//! Each hot loop is written once, as plain branch-free Rust in an `#[inline(always)]` body,
//! and instantiated three times: for the baseline target and, on x86_64, inside a
//! `#[target_feature(enable = "avx2,fma")]` function, where LLVM vectorises it 8 lanes wide
//! instead of 4, and one with AVX-512 as well (16 lanes). Each call names an [`Isa`], the
//! token of `aeos-isa` that only run-time detection creates. Rust never contracts
//! `a * b + c` into a fused multiply-add, and every operation used (add, mul, div, sqrt,
//! min, max, compare, convert) is correctly rounded in all, so the instantiations give
//! bit-identical results (tests check it).

pub(crate) use aeos_isa::Isa;

/// Defines `fn $name(isa: Isa, args...) -> ret` running `$body` compiled for `isa`.
/// `$body` must be safe code; each instantiation for extra instruction sets is only called
/// for an [`Isa`] of its level, which only run-time detection creates.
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

            match isa.level() {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: an `Isa` of level `Avx2Fma` exists only where run-time detection
                // found AVX2 and FMA on this CPU.
                aeos_isa::Level::Avx2Fma => unsafe { avx2_fma($($arg),*) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: an `Isa` of level `Avx512` or above exists only where run-time
                // detection found AVX-512 F, VL, DQ and BW, AVX2 and FMA on this CPU.
                aeos_isa::Level::Avx512 | aeos_isa::Level::Avx512Vnni => unsafe {
                    avx512($($arg),*)
                },
                aeos_isa::Level::Baseline => body($($arg),*),
            }
        }
    };
}

pub(crate) use multiversion;
