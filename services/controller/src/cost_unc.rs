//! The exploitation cost C_unc(theta): periodic piecewise-linear interpolation of the
//! uncertainty profile U_s = U(theta_0 + s dtheta), s = 0..N-1, with N dtheta = 2 pi.
//!
//! Only whole-circle profiles are accepted: a partial profile has no value to interpolate
//! towards outside its arc, and inventing one would steer the rotor on made-up data.
//!
//! For the solver, [`UncertaintyCost::smoothed`] rounds each kink over a band of
//! `kink_smoothing * dtheta` on either side by a quadratic that matches the two lines'
//! values and slopes at the band's edges; outside the bands it is exactly the interpolant.
//! The kinks are where the MPC optimum of a piecewise-linear cost usually sits (a local
//! minimum of U is a knot), and there the gradient is undefined; the band gives the solver
//! a C^1 objective with a true stationary point and a finite implicit gradient. Within a
//! band the value differs from the interpolant by at most |slope change| * band / 4.

use crate::knot_index::{rem_euclid_knots, MAX_KNOTS};
use aeos_types::{UncertaintyProfile, UNCERTAINTY_MAX_SAMPLES};
use serde::Deserialize;
use std::f64::consts::TAU;

const _: () = assert!(UNCERTAINTY_MAX_SAMPLES <= MAX_KNOTS);

/// Relative tolerance on `len * delta_theta = 2 pi`.
const COVERAGE_TOLERANCE: f64 = 1e-6;

/// How the profile's values are scaled before use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum UncertaintyScale {
    /// Divided by their mean, so that C_unc is about 1 and its weight is scale-free
    /// (U = tr(Sigma) changes by orders of magnitude between scenes).
    #[default]
    Mean,
    /// As published.
    Raw,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CostError {
    #[error("uncertainty profile: len is 0")]
    Empty,
    #[error("uncertainty profile: len {len} exceeds the capacity {UNCERTAINTY_MAX_SAMPLES}")]
    TooLong { len: usize },
    #[error("uncertainty profile: {field} is not finite ({value})")]
    NonFiniteField { field: &'static str, value: f64 },
    #[error("uncertainty profile: values[{index}] = {value} is not a finite non-negative number")]
    BadValue { index: usize, value: f64 },
    #[error("uncertainty profile: delta_theta {delta_theta} must be positive")]
    BadSpacing { delta_theta: f64 },
    #[error(
        "uncertainty profile: len * delta_theta = {covered} rad does not cover 2 pi \
         (partial profiles are refused)"
    )]
    NotCovering { covered: f64 },
    #[error("uncertainty profile: all values are 0, cannot scale by the mean")]
    ZeroMean,
    #[error("kink_smoothing {0} must be in [0, 0.5)")]
    BadSmoothing(f64),
}

/// C_unc near one angle, as the solver sees it: value, slope and curvature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostPiece {
    pub value: f64,
    pub slope: f64,
    pub curvature: f64,
}

/// Where an angle falls: knot index `i` and fraction `frac` in [0, 1) towards knot i + 1.
#[derive(Debug, Clone, Copy)]
struct Position {
    i: usize,
    frac: f64,
}

/// C_unc built from one [`UncertaintyProfile`]; storage is inline, so rebuilding from a new
/// profile allocates nothing.
#[derive(Debug, Clone)]
pub struct UncertaintyCost {
    theta0: f64,
    delta_theta: f64,
    inv_delta_theta: f64,
    len: usize,
    values: [f64; UNCERTAINTY_MAX_SAMPLES],
    /// `slopes[i] = (values[i + 1] - values[i]) / delta_theta`, cyclically.
    slopes: [f64; UNCERTAINTY_MAX_SAMPLES],
    /// The factor the published values were multiplied by.
    scale: f64,
    kink_smoothing: f64,
}

impl UncertaintyCost {
    /// An empty cost (len 0) to be filled with [`UncertaintyCost::rebuild`].
    pub fn new(kink_smoothing: f64) -> Result<Self, CostError> {
        if !(0.0..0.5).contains(&kink_smoothing) {
            return Err(CostError::BadSmoothing(kink_smoothing));
        }
        Ok(Self {
            theta0: 0.0,
            delta_theta: 1.0,
            inv_delta_theta: 1.0,
            len: 0,
            values: [0.0; UNCERTAINTY_MAX_SAMPLES],
            slopes: [0.0; UNCERTAINTY_MAX_SAMPLES],
            scale: 1.0,
            kink_smoothing,
        })
    }

    pub fn from_profile(
        profile: &UncertaintyProfile,
        scale: UncertaintyScale,
        kink_smoothing: f64,
    ) -> Result<Self, CostError> {
        let mut cost = Self::new(kink_smoothing)?;
        cost.rebuild(profile, scale)?;
        Ok(cost)
    }

    /// Replaces the profile. On error the cost is left empty (`len() == 0`).
    pub fn rebuild(
        &mut self,
        profile: &UncertaintyProfile,
        scale: UncertaintyScale,
    ) -> Result<(), CostError> {
        self.len = 0;
        let len = profile.len as usize;
        if len == 0 {
            return Err(CostError::Empty);
        }
        if len > UNCERTAINTY_MAX_SAMPLES {
            return Err(CostError::TooLong { len });
        }
        if !profile.theta0.is_finite() {
            return Err(CostError::NonFiniteField {
                field: "theta0",
                value: profile.theta0,
            });
        }
        let dtheta = profile.delta_theta;
        if !dtheta.is_finite() {
            return Err(CostError::NonFiniteField {
                field: "delta_theta",
                value: dtheta,
            });
        }
        if dtheta <= 0.0 {
            return Err(CostError::BadSpacing {
                delta_theta: dtheta,
            });
        }
        let covered = dtheta * len as f64;
        if (covered - TAU).abs() > COVERAGE_TOLERANCE * TAU {
            return Err(CostError::NotCovering { covered });
        }
        let mut sum = 0.0;
        for (index, &value) in profile.values[..len].iter().enumerate() {
            if !(value.is_finite() && value >= 0.0) {
                return Err(CostError::BadValue { index, value });
            }
            sum += value;
        }
        let factor = match scale {
            UncertaintyScale::Raw => 1.0,
            UncertaintyScale::Mean if sum > 0.0 => len as f64 / sum,
            UncertaintyScale::Mean => return Err(CostError::ZeroMean),
        };
        // The grid is taken as exactly 2 pi / len so that the interpolant closes on itself.
        let dtheta = TAU / len as f64;
        for (dst, &src) in self.values.iter_mut().zip(&profile.values[..len]) {
            *dst = src * factor;
        }
        for i in 0..len {
            let next = self.values[(i + 1) % len];
            self.slopes[i] = (next - self.values[i]) / dtheta;
        }
        self.theta0 = profile.theta0;
        self.delta_theta = dtheta;
        self.inv_delta_theta = 1.0 / dtheta;
        self.scale = factor;
        self.len = len;
        Ok(())
    }

    /// Number of knots (0 when empty).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn theta0(&self) -> f64 {
        self.theta0
    }

    pub fn delta_theta(&self) -> f64 {
        self.delta_theta
    }

    /// The factor the published values were multiplied by (1 for [`UncertaintyScale::Raw`]).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The (scaled) knot values.
    pub fn knots(&self) -> &[f64] {
        &self.values[..self.len]
    }

    pub fn kink_smoothing(&self) -> f64 {
        self.kink_smoothing
    }

    #[inline]
    fn locate(&self, theta: f64) -> Position {
        let s = rem_euclid_knots((theta - self.theta0) * self.inv_delta_theta, self.len);
        // s >= 0, so the cast is the floor; rem_euclid can round up to exactly len.
        let i = (s as usize).min(self.len - 1);
        Position {
            i,
            frac: (s - i as f64).clamp(0.0, 1.0),
        }
    }

    /// C_unc(theta), the exact interpolant. Empty cost: 0.
    #[inline]
    pub fn value(&self, theta: f64) -> f64 {
        if self.len == 0 {
            return 0.0;
        }
        let p = self.locate(theta);
        self.values[p.i] + p.frac * self.slopes[p.i] * self.delta_theta
    }

    /// The slope of the linear piece containing theta (the right-hand one at a knot).
    #[inline]
    pub fn slope(&self, theta: f64) -> f64 {
        if self.len == 0 {
            return 0.0;
        }
        self.slopes[self.locate(theta).i]
    }

    /// Value, slope and curvature of the kink-smoothed C_unc (see the module documentation).
    #[inline]
    pub fn smoothed(&self, theta: f64) -> CostPiece {
        if self.len == 0 {
            return CostPiece {
                value: 0.0,
                slope: 0.0,
                curvature: 0.0,
            };
        }
        let Position { i, frac } = self.locate(theta);
        let eta = self.kink_smoothing;
        let n = self.len;
        let (knot, u) = if frac < eta {
            (i, frac * self.delta_theta)
        } else if frac > 1.0 - eta {
            (
                if i + 1 == n { 0 } else { i + 1 },
                (frac - 1.0) * self.delta_theta,
            )
        } else {
            return CostPiece {
                value: self.values[i] + frac * self.slopes[i] * self.delta_theta,
                slope: self.slopes[i],
                curvature: 0.0,
            };
        };
        let half_band = eta * self.delta_theta;
        let left = self.slopes[if knot == 0 { n - 1 } else { knot - 1 }];
        let right = self.slopes[knot];
        let jump = right - left;
        let w = u + half_band;
        CostPiece {
            value: self.values[knot] + left * u + jump * w * w / (4.0 * half_band),
            slope: left + jump * w / (2.0 * half_band),
            curvature: jump / (2.0 * half_band),
        }
    }
}
