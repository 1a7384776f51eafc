//! Interpolating quintic splines (C4: continuous up to the fourth derivative) per channel.
//!
//! A trajectory's attitude is derived from its acceleration (thrust along body z), so the
//! angular velocity depends on the third derivative of position and the angular
//! acceleration on the fourth. A cubic spline (C2) would make the synthetic gyro jump at
//! every knot; the quintic spline keeps both continuous.
//!
//! Each segment is a quintic Hermite polynomial fixed by value, first and second derivative
//! at its two knots. The unknown derivatives at the knots come from requiring continuous
//! third and fourth derivatives at every interior knot, plus two end conditions at each
//! end, solved as one banded linear system (bandwidth 3 below and 3 above the diagonal).

/// End conditions of a spline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ends {
    /// First and second derivatives zero at both ends (a vehicle at rest, hovering).
    Rest,
    /// Third and fourth derivatives zero at both ends (the natural quintic spline, which
    /// minimises the integral of the squared third derivative).
    Natural,
}

/// One segment's polynomial `c[0] + c[1] τ + ... + c[5] τ^5`, τ in seconds from its start.
pub(crate) type Quintic = [f64; 6];

/// Value and derivatives 0..=4 at τ.
#[inline]
pub(crate) fn eval4(c: &Quintic, t: f64) -> [f64; 5] {
    [
        c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5])))),
        c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5]))),
        2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5])),
        6.0 * c[3] + t * (24.0 * c[4] + t * 60.0 * c[5]),
        24.0 * c[4] + t * 120.0 * c[5],
    ]
}

/// Value and derivatives 0..=2 at τ.
#[inline]
pub(crate) fn eval2(c: &Quintic, t: f64) -> [f64; 3] {
    [
        c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5])))),
        c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5]))),
        2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5])),
    ]
}

/// Value and second derivative at τ (what a pose needs: position and acceleration).
#[inline]
pub(crate) fn eval_value_and_second(c: &Quintic, t: f64) -> (f64, f64) {
    (
        c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5])))),
        2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5])),
    )
}

/// The quintic on `[0, h]` with the given value, first and second derivative at both ends.
pub(crate) fn hermite(h: f64, y0: f64, v0: f64, a0: f64, y1: f64, v1: f64, a1: f64) -> Quintic {
    let d = y1 - y0 - v0 * h - 0.5 * a0 * h * h;
    let dv = (v1 - v0 - a0 * h) * h;
    let da = (a1 - a0) * h * h;
    let c3 = 10.0 * d - 4.0 * dv + 0.5 * da;
    let c4 = -15.0 * d + 7.0 * dv - da;
    let c5 = 6.0 * d - 3.0 * dv + 0.5 * da;
    let h2 = h * h;
    let h3 = h2 * h;
    [y0, v0, 0.5 * a0, c3 / h3, c4 / (h3 * h), c5 / (h3 * h2)]
}

/// Third and fourth derivatives at the start and the end of a Hermite segment, as linear
/// maps of its data `[y0, v0, a0, y1, v1, a1]`: rows `j0, s0, j1, s1`.
fn end_maps(h: f64) -> [[f64; 6]; 4] {
    let mut out = [[0.0; 6]; 4];
    for k in 0..6 {
        let mut e = [0.0; 6];
        e[k] = 1.0;
        let c = hermite(h, e[0], e[1], e[2], e[3], e[4], e[5]);
        let start = eval4(&c, 0.0);
        let end = eval4(&c, h);
        out[0][k] = start[3];
        out[1][k] = start[4];
        out[2][k] = end[3];
        out[3][k] = end[4];
    }
    out
}

/// The interpolating quintic spline through `(t[i], y[i])`: one polynomial per interval.
/// `t` strictly increasing with at least two knots (checked by the caller). `None` if the
/// linear system is numerically singular.
pub(crate) fn quintic_spline(t: &[f64], y: &[f64], ends: Ends) -> Option<Vec<Quintic>> {
    let knots = t.len();
    debug_assert!(knots >= 2 && y.len() == knots);
    let n = knots - 1;
    if n == 1 && ends == Ends::Natural {
        // Two knots leave the natural conditions underdetermined: the straight line.
        let h = t[1] - t[0];
        let v = (y[1] - y[0]) / h;
        return Some(vec![hermite(h, y[0], v, 0.0, y[1], v, 0.0)]);
    }
    // Unknowns: [v_0, a_0, v_1, a_1, ..., v_n, a_n].
    let size = 2 * knots;
    let mut m = Banded::new(size, 3, 3);
    let mut rhs = vec![0.0; size];
    let maps: Vec<[[f64; 6]; 4]> = t.windows(2).map(|w| end_maps(w[1] - w[0])).collect();
    // Adds `coef · [y_i, v_i, a_i, y_{i+1}, v_{i+1}, a_{i+1}]` of segment `seg` to `row`.
    let add =
        |m: &mut Banded, rhs: &mut [f64], row: usize, seg: usize, coef: &[f64; 6], sign: f64| {
            rhs[row] -= sign * (coef[0] * y[seg] + coef[3] * y[seg + 1]);
            m.add(row, 2 * seg, sign * coef[1]);
            m.add(row, 2 * seg + 1, sign * coef[2]);
            m.add(row, 2 * seg + 2, sign * coef[4]);
            m.add(row, 2 * seg + 3, sign * coef[5]);
        };
    match ends {
        Ends::Rest => {
            m.add(0, 0, 1.0);
            m.add(1, 1, 1.0);
            m.add(2 * n, 2 * n, 1.0);
            m.add(2 * n + 1, 2 * n + 1, 1.0);
        }
        Ends::Natural => {
            add(&mut m, &mut rhs, 0, 0, &maps[0][0], 1.0);
            add(&mut m, &mut rhs, 1, 0, &maps[0][1], 1.0);
            add(&mut m, &mut rhs, 2 * n, n - 1, &maps[n - 1][2], 1.0);
            add(&mut m, &mut rhs, 2 * n + 1, n - 1, &maps[n - 1][3], 1.0);
        }
    }
    for i in 1..n {
        // Third derivative: end of segment i-1 equals start of segment i; then the fourth.
        add(&mut m, &mut rhs, 2 * i, i - 1, &maps[i - 1][2], 1.0);
        add(&mut m, &mut rhs, 2 * i, i, &maps[i][0], -1.0);
        add(&mut m, &mut rhs, 2 * i + 1, i - 1, &maps[i - 1][3], 1.0);
        add(&mut m, &mut rhs, 2 * i + 1, i, &maps[i][1], -1.0);
    }
    m.equilibrate(&mut rhs);
    let x = m.solve(rhs)?;
    Some(
        (0..n)
            .map(|i| {
                hermite(
                    t[i + 1] - t[i],
                    y[i],
                    x[2 * i],
                    x[2 * i + 1],
                    y[i + 1],
                    x[2 * i + 2],
                    x[2 * i + 3],
                )
            })
            .collect(),
    )
}

/// A square banded matrix in LAPACK-style column storage with room for the fill-in of
/// partial pivoting: column `j` keeps rows `j - kl - ku ..= j + kl`.
struct Banded {
    n: usize,
    kl: usize,
    ku: usize,
    ld: usize,
    data: Vec<f64>,
}

impl Banded {
    fn new(n: usize, kl: usize, ku: usize) -> Self {
        let ld = 2 * kl + ku + 1;
        Self {
            n,
            kl,
            ku,
            ld,
            data: vec![0.0; ld * n],
        }
    }

    #[inline]
    fn idx(&self, i: usize, j: usize) -> usize {
        debug_assert!(i + self.kl + self.ku >= j && i <= j + self.kl);
        j * self.ld + (i + self.kl + self.ku - j)
    }

    fn add(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(j <= i + self.ku, "entry ({i}, {j}) outside the band");
        let k = self.idx(i, j);
        self.data[k] += v;
    }

    fn get(&self, i: usize, j: usize) -> f64 {
        self.data[self.idx(i, j)]
    }

    /// Scales every row to a largest entry of one, so that pivoting compares like with like
    /// (rows of short and long segments differ by powers of the segment length).
    fn equilibrate(&mut self, rhs: &mut [f64]) {
        for (i, r) in rhs.iter_mut().enumerate() {
            let band = i.saturating_sub(self.kl)..=(i + self.ku).min(self.n - 1);
            let scale = band
                .clone()
                .map(|j| self.get(i, j).abs())
                .fold(0.0, f64::max);
            if scale > 0.0 {
                for j in band {
                    let k = self.idx(i, j);
                    self.data[k] /= scale;
                }
                *r /= scale;
            }
        }
    }

    /// Gaussian elimination with partial pivoting; consumes the matrix.
    fn solve(mut self, mut b: Vec<f64>) -> Option<Vec<f64>> {
        let n = self.n;
        let reach = self.kl + self.ku;
        for k in 0..n {
            let last = (k + self.kl).min(n - 1);
            let mut p = k;
            let mut best = self.get(k, k).abs();
            for i in k + 1..=last {
                let v = self.get(i, k).abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return None;
            }
            let cols_end = (k + reach).min(n - 1);
            if p != k {
                for c in k..=cols_end {
                    let (a, bb) = (self.idx(k, c), self.idx(p, c));
                    self.data.swap(a, bb);
                }
                b.swap(k, p);
            }
            let pivot = self.get(k, k);
            for i in k + 1..=last {
                let f = self.get(i, k) / pivot;
                if f != 0.0 {
                    for c in k + 1..=cols_end {
                        let v = self.get(k, c);
                        let q = self.idx(i, c);
                        self.data[q] -= f * v;
                    }
                    b[i] -= f * b[k];
                    let q = self.idx(i, k);
                    self.data[q] = 0.0;
                }
            }
        }
        let mut x = vec![0.0; n];
        for k in (0..n).rev() {
            let end = (k + reach).min(n - 1);
            let mut s = b[k];
            for (c, xc) in x.iter().enumerate().take(end + 1).skip(k + 1) {
                s -= self.get(k, c) * xc;
            }
            x[k] = s / self.get(k, k);
            if !x[k].is_finite() {
                return None;
            }
        }
        Some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_continuity(t: &[f64], segs: &[Quintic]) {
        for i in 1..segs.len() {
            let h = t[i] - t[i - 1];
            let a = eval4(&segs[i - 1], h);
            let b = eval4(&segs[i], 0.0);
            for d in 0..5 {
                let scale = 1.0 + a[d].abs().max(b[d].abs());
                assert!(
                    (a[d] - b[d]).abs() < 1e-8 * scale,
                    "knot {i} derivative {d}: {} vs {}",
                    a[d],
                    b[d]
                );
            }
        }
    }

    #[test]
    fn spline_interpolates_and_is_c4_with_uneven_knots() {
        let t = [0.0, 0.5, 0.9, 2.0, 2.1, 4.0, 30.0, 30.5];
        let y = [0.0, 1.0, -0.5, 2.0, 2.2, 0.0, 3.0, 3.1];
        for ends in [Ends::Rest, Ends::Natural] {
            let s = quintic_spline(&t, &y, ends).unwrap();
            for i in 0..s.len() {
                assert!((eval4(&s[i], 0.0)[0] - y[i]).abs() < 1e-12);
                assert!((eval4(&s[i], t[i + 1] - t[i])[0] - y[i + 1]).abs() < 1e-9);
            }
            check_continuity(&t, &s);
            let first = eval4(&s[0], 0.0);
            let last = eval4(&s[s.len() - 1], t[7] - t[6]);
            match ends {
                Ends::Rest => {
                    assert!(first[1].abs() < 1e-12 && first[2].abs() < 1e-12);
                    assert!(last[1].abs() < 1e-9 && last[2].abs() < 1e-9);
                }
                Ends::Natural => {
                    assert!(first[3].abs() < 1e-8 && first[4].abs() < 1e-8);
                    assert!(last[3].abs() < 1e-8 && last[4].abs() < 1e-8);
                }
            }
        }
    }

    #[test]
    fn natural_spline_reproduces_quadratics() {
        // A natural quintic spline reproduces polynomials of degree <= 2 exactly.
        let t = [0.0, 1.0, 1.5, 3.0, 3.2, 5.0];
        let f = |x: f64| 1.0 - 2.0 * x + 0.75 * x * x;
        let y: Vec<f64> = t.iter().map(|&x| f(x)).collect();
        let s = quintic_spline(&t, &y, Ends::Natural).unwrap();
        for (i, seg) in s.iter().enumerate() {
            for k in 0..=10 {
                let tau = (t[i + 1] - t[i]) * k as f64 / 10.0;
                assert!((eval4(seg, tau)[0] - f(t[i] + tau)).abs() < 1e-10);
            }
        }
    }
}
