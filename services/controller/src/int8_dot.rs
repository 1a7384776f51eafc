//! Exact u8 x i8 dot products of one activation vector with eight weight rows at a time,
//! accumulated in i32: AVX-512 VNNI, AVX2, or portable scalar code, chosen at run time.
//! Integer arithmetic is exact, so every kernel gives bit-identical results.

/// Rows processed together: the activation vector is loaded once for eight rows, and the
/// eight accumulators hide the multiply-add latency.
pub const ROW_BLOCK: usize = 8;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DotKernel {
    /// `vpdpbusd` on 512-bit vectors (64 multiply-adds per instruction); lengths % 64 == 0.
    Avx512Vnni,
    /// Widen to i16, `vpmaddwd`; lengths % 16 == 0.
    Avx2,
    Scalar,
}

impl DotKernel {
    /// The fastest kernel this CPU runs for rows of every length in `lengths`.
    pub fn detect(lengths: &[usize]) -> DotKernel {
        [DotKernel::Avx512Vnni, DotKernel::Avx2]
            .into_iter()
            .find(|k| k.supports(lengths))
            .unwrap_or(DotKernel::Scalar)
    }

    /// Whether this CPU runs the kernel for rows of every length in `lengths`.
    pub fn supports(self, lengths: &[usize]) -> bool {
        let multiple = match self {
            DotKernel::Avx512Vnni => 64,
            DotKernel::Avx2 => 16,
            DotKernel::Scalar => return true,
        };
        lengths.iter().all(|n| n % multiple == 0) && self.cpu_has()
    }

    #[cfg(target_arch = "x86_64")]
    fn cpu_has(self) -> bool {
        match self {
            DotKernel::Avx512Vnni => {
                is_x86_feature_detected!("avx512f")
                    && is_x86_feature_detected!("avx512bw")
                    && is_x86_feature_detected!("avx512vnni")
            }
            DotKernel::Avx2 => is_x86_feature_detected!("avx2"),
            DotKernel::Scalar => true,
        }
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn cpu_has(self) -> bool {
        self == DotKernel::Scalar
    }

    /// `out[r] = sum_i x[i] * rows[r * n + i]` for r < 8, n = x.len(). The caller chose
    /// `self` with [`DotKernel::supports`] for n.
    #[inline]
    pub fn dot_rows(self, x: &[u8], rows: &[i8]) -> [i32; ROW_BLOCK] {
        let n = x.len();
        assert_eq!(rows.len(), ROW_BLOCK * n, "weight block shape");
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `supports` checked the CPU features and the length multiple; the
            // assert above bounds every load.
            DotKernel::Avx512Vnni => unsafe { x86::dot_rows_vnni512(x, rows) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            DotKernel::Avx2 => unsafe { x86::dot_rows_avx2(x, rows) },
            _ => dot_rows_scalar(x, rows),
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
    fn every_supported_kernel_matches_scalar() {
        let mut rng = SplitMix64::new(5);
        for n in [64usize, 256, 3200] {
            let x: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            let mut rows: Vec<i8> = (0..ROW_BLOCK * n).map(|_| rng.next_u64() as i8).collect();
            // Extremes: 255 * -128 everywhere in row 0.
            for v in &mut rows[..n] {
                *v = -128;
            }
            let mut x_max = x.clone();
            x_max.iter_mut().for_each(|v| *v = 255);
            for input in [&x, &x_max] {
                let want = DotKernel::Scalar.dot_rows(input, &rows);
                for k in [DotKernel::Avx512Vnni, DotKernel::Avx2] {
                    if k.supports(&[n]) {
                        assert_eq!(k.dot_rows(input, &rows), want, "{k:?} n = {n}");
                    }
                }
            }
        }
    }
}
