//! Exact u8 x i8 dot products of one activation vector with eight weight rows at a time,
//! accumulated in i32: AVX-512 VNNI, AVX2, or portable scalar code, chosen at run time.
//! Integer arithmetic is exact, so every kernel gives bit-identical results.

use aeos_isa::{Isa, Level};

/// Rows processed together: the activation vector is loaded once for eight rows, and the
/// eight accumulators hide the multiply-add latency.
pub const ROW_BLOCK: usize = 8;

/// A dot-product kernel this CPU runs, for rows of lengths it was chosen for: made only
/// from an [`Isa`], the token of run-time detection.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct DotKernel {
    kind: KernelKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KernelKind {
    /// `vpdpbusd` on 512-bit vectors (64 multiply-adds per instruction); lengths % 64 == 0.
    #[cfg(target_arch = "x86_64")]
    Avx512Vnni,
    /// Widen to i16, `vpmaddwd`; lengths % 16 == 0.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    Scalar,
}

impl KernelKind {
    /// The multiple of which every row length must be.
    #[inline]
    fn length_multiple(self) -> usize {
        match self {
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx512Vnni => 64,
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx2 => 16,
            KernelKind::Scalar => 1,
        }
    }
}

/// The kernel's name alone (`Avx512Vnni`, `Avx2`, `Scalar`), as logged.
impl std::fmt::Debug for DotKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.kind.fmt(f)
    }
}

impl DotKernel {
    /// The portable kernel, for rows of any length.
    pub const SCALAR: DotKernel = DotKernel {
        kind: KernelKind::Scalar,
    };

    /// The fastest kernel `isa` allows for rows of every length in `lengths`.
    pub fn for_isa(isa: Isa, lengths: &[usize]) -> DotKernel {
        Self::usable(isa, lengths)
            .next()
            .unwrap_or(DotKernel::SCALAR)
    }

    /// Every kernel `isa` allows for rows of every length in `lengths`, fastest first, the
    /// scalar one last: for benches and tests that compare them.
    pub fn usable(isa: Isa, lengths: &[usize]) -> impl Iterator<Item = DotKernel> + '_ {
        let candidates: &[KernelKind] = match isa.level() {
            Level::Baseline => &[KernelKind::Scalar],
            #[cfg(target_arch = "x86_64")]
            Level::Avx2Fma | Level::Avx512 => &[KernelKind::Avx2, KernelKind::Scalar],
            #[cfg(target_arch = "x86_64")]
            Level::Avx512Vnni => &[KernelKind::Avx512Vnni, KernelKind::Avx2, KernelKind::Scalar],
        };
        candidates
            .iter()
            .copied()
            .filter(move |k| lengths.iter().all(|n| n % k.length_multiple() == 0))
            .map(|kind| DotKernel { kind })
    }

    /// `out[r] = sum_i x[i] * rows[r * n + i]` for r < 8, n = x.len(), a length the kernel
    /// was chosen for.
    #[inline]
    pub fn dot_rows(self, x: &[u8], rows: &[i8]) -> [i32; ROW_BLOCK] {
        let n = x.len();
        assert_eq!(rows.len(), ROW_BLOCK * n, "weight block shape");
        assert_eq!(
            n % self.kind.length_multiple(),
            0,
            "row length for {self:?}"
        );
        match self.kind {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `KernelKind::Avx512Vnni` comes only from an `Isa` of level
            // `Avx512Vnni`, which run-time detection creates only on a CPU with AVX-512 F,
            // BW and VNNI; the asserts above bound every load.
            KernelKind::Avx512Vnni => unsafe { x86::dot_rows_vnni512(x, rows) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `KernelKind::Avx2` comes only from an `Isa` of level `Avx2Fma` or
            // above, which run-time detection creates only on a CPU with AVX2; the asserts
            // above bound every load.
            KernelKind::Avx2 => unsafe { x86::dot_rows_avx2(x, rows) },
            KernelKind::Scalar => dot_rows_scalar(x, rows),
        }
    }
}

fn dot_rows_scalar(x: &[u8], rows: &[i8]) -> [i32; ROW_BLOCK] {
    let mut out = [0i32; ROW_BLOCK];
    for (r, row) in rows.chunks_exact(x.len()).enumerate() {
        out[r] = x.iter().zip(row).map(|(&a, &b)| a as i32 * b as i32).sum();
    }
    out
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::ROW_BLOCK;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
    pub(super) unsafe fn dot_rows_vnni512(x: &[u8], rows: &[i8]) -> [i32; ROW_BLOCK] {
        let n = x.len();
        let mut acc = [_mm512_setzero_si512(); ROW_BLOCK];
        let mut i = 0;
        while i + 64 <= n {
            let xv = _mm512_loadu_si512(x.as_ptr().add(i).cast());
            for (r, a) in acc.iter_mut().enumerate() {
                let w = _mm512_loadu_si512(rows.as_ptr().add(r * n + i).cast());
                *a = _mm512_dpbusd_epi32(*a, xv, w);
            }
            i += 64;
        }
        let mut out = [0i32; ROW_BLOCK];
        for (o, a) in out.iter_mut().zip(acc) {
            *o = _mm512_reduce_add_epi32(a);
        }
        out
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn dot_rows_avx2(x: &[u8], rows: &[i8]) -> [i32; ROW_BLOCK] {
        let n = x.len();
        let mut acc = [_mm256_setzero_si256(); ROW_BLOCK];
        let mut i = 0;
        while i + 16 <= n {
            let xv = _mm256_cvtepu8_epi16(_mm_loadu_si128(x.as_ptr().add(i).cast()));
            for (r, a) in acc.iter_mut().enumerate() {
                let w = _mm256_cvtepi8_epi16(_mm_loadu_si128(rows.as_ptr().add(r * n + i).cast()));
                *a = _mm256_add_epi32(*a, _mm256_madd_epi16(xv, w));
            }
            i += 16;
        }
        let mut out = [0i32; ROW_BLOCK];
        for (o, a) in out.iter_mut().zip(acc) {
            let mut lanes = [0i32; 8];
            _mm256_storeu_si256(lanes.as_mut_ptr().cast(), a);
            *o = lanes.iter().sum();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn a_kernel_is_chosen_only_for_lengths_it_handles() {
        for isa in Isa::all_available() {
            assert_eq!(DotKernel::for_isa(isa, &[64, 24]).kind, KernelKind::Scalar);
            let kernel = DotKernel::for_isa(isa, &[64, 128]);
            assert_eq!(kernel.kind.length_multiple() > 1, isa != Isa::baseline());
            for lengths in [&[48usize, 16][..], &[3200, 256]] {
                let usable: Vec<DotKernel> = DotKernel::usable(isa, lengths).collect();
                assert_eq!(usable.first(), Some(&DotKernel::for_isa(isa, lengths)));
                assert_eq!(usable.last(), Some(&DotKernel::SCALAR));
                for k in usable {
                    assert!(lengths.iter().all(|n| n % k.kind.length_multiple() == 0));
                }
            }
        }
    }

    #[test]
    fn every_supported_kernel_matches_scalar() {
        let mut rng = SplitMix64::new(5);
        for n in [64usize, 256, 3200] {
            let x: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            let mut rows: Vec<i8> = (0..ROW_BLOCK * n).map(|_| rng.next_u64() as i8).collect();
            // Extremes: 255 * -128 everywhere in row 0, 255 * 127 in row 1.
            for v in &mut rows[..n] {
                *v = -128;
            }
            for v in &mut rows[n..2 * n] {
                *v = 127;
            }
            let mut x_max = x.clone();
            x_max.iter_mut().for_each(|v| *v = 255);
            for input in [&x, &x_max] {
                let want = DotKernel::SCALAR.dot_rows(input, &rows);
                for isa in Isa::all_available() {
                    for kernel in DotKernel::usable(isa, &[n]) {
                        assert_eq!(kernel.dot_rows(input, &rows), want, "{kernel:?} n = {n}");
                    }
                }
            }
        }
    }
}
