//! Absolute pose error (APE, translation part, metres) of an estimated trajectory against a
//! reference, computed the way `evo_ape` (evo 1.38) does it, so that the figures agree with
//! evo's to floating-point rounding:
//!
//! 1. [`associate`]: the poses of the trajectory with *fewer* poses (the estimate when both
//!    have as many) are each matched to the nearest stamp of the other within `max_diff`;
//!    the time offset is added to the estimate's stamps. Matches are not made unique: two
//!    stamps of the sparser trajectory may share one pose of the denser.
//! 2. Optional alignment of the matched estimate positions onto the reference positions
//!    with [`umeyama`]: SE(3) (`evo_ape -a`) or Sim(3) (`evo_ape -a --correct_scale`).
//! 3. The error of pair *i* is `|p_est,i - p_ref,i|`; the statistics are those of
//!    evo's `PE.get_all_statistics`: rmse, mean, median (mean of the middle two for an even
//!    count), population std, min, max and sse.
//!
//! Trajectories are read with [`read_tum_as_evo`]: `aeos_sim`'s strict TUM reader, except
//! that, like evo, it keeps stamps that do not increase (the TUM fr2/desk ground truth has
//! two poses at 1311868229.5760 s) and reports them instead of failing.
//!
//! This is a re-implementation of the method, not a copy of evo's (GPL) code.

use std::fmt;
use std::path::Path;

use aeos_sim::motion::{read_tum_lines, TumError, TumSample};
use glam::{DMat3, DVec3};
use nalgebra::{DMatrix, Matrix3, Vector3};
use serde::Serialize;

/// How the estimate is aligned to the reference before the errors are taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Alignment {
    /// No alignment (`evo_ape` without `-a`).
    None,
    /// Rotation and translation, Umeyama's method (`evo_ape -a`).
    Se3,
    /// Rotation, translation and scale, Umeyama's method (`evo_ape -a --correct_scale`).
    Sim3,
}

impl Alignment {
    pub fn name(self) -> &'static str {
        match self {
            Alignment::None => "none",
            Alignment::Se3 => "se3",
            Alignment::Sim3 => "sim3",
        }
    }

    /// How evo titles it.
    pub fn describe(self) -> &'static str {
        match self {
            Alignment::None => "not aligned",
            Alignment::Se3 => "with SE(3) Umeyama alignment",
            Alignment::Sim3 => "with Sim(3) Umeyama alignment",
        }
    }
}

impl fmt::Display for Alignment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// APE statistics in metres over the matched pose pairs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ApeResult {
    /// Matched pose pairs.
    pub pairs: usize,
    pub alignment: Alignment,
    /// Scale applied to the estimate (1 unless [`Alignment::Sim3`]).
    pub scale: f64,
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    /// Population standard deviation (numpy's `std`, ddof = 0).
    pub std: f64,
    pub min: f64,
    pub max: f64,
    /// Sum of squared errors.
    pub sse: f64,
    /// Per pair: (reference index, estimate index, aligned estimate position, error m).
    #[serde(skip)]
    pub per_pair: Vec<(usize, usize, DVec3, f64)>,
}

/// Why APE could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ApeError {
    #[error("the {0} trajectory has no poses")]
    Empty(&'static str),
    #[error(
        "no pose pairs within {max_diff_s} s{}: reference spans {:.6}..{:.6} s, estimate spans {:.6}..{:.6} s",
        offset_note(*offset_s),
        reference_span.0,
        reference_span.1,
        estimate_span.0,
        estimate_span.1
    )]
    NoPairs {
        max_diff_s: f64,
        offset_s: f64,
        reference_span: (f64, f64),
        estimate_span: (f64, f64),
    },
    #[error("{pairs} pose pairs, but an alignment needs at least {needed}")]
    TooFewPairs { pairs: usize, needed: usize },
    #[error("{from} source points but {to} target points")]
    LengthMismatch { from: usize, to: usize },
    #[error(
        "degenerate alignment: the matched positions are collinear or coincident \
         (singular values of their covariance {:.3e}, {:.3e}, {:.3e} m^2)",
        singular_values[0],
        singular_values[1],
        singular_values[2]
    )]
    Degenerate { singular_values: [f64; 3] },
    #[error("a matched position is not finite")]
    NotFinite,
}

fn offset_note(offset_s: f64) -> String {
    if offset_s == 0.0 {
        String::new()
    } else {
        format!(" (estimate offset {offset_s:+} s)")
    }
}

/// A stamp of a TUM file that is not after the previous one (kept by [`read_tum_as_evo`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonIncreasingStamp {
    /// 1-based line of the file.
    pub line: usize,
    pub time_s: f64,
    pub previous_s: f64,
}

/// Reads a TUM trajectory as evo does: with `aeos_sim::motion::read_tum`'s checks of every line (8 finite
/// numbers, a non-zero quaternion), but stamps that equal or precede the previous one are
/// kept, in file order, and listed in the second value (evo reads them silently; its
/// association then picks among equal stamps by its search order, and falls back to a
/// linear search for unsorted ones).
pub fn read_tum_as_evo(path: &Path) -> Result<(Vec<TumSample>, Vec<NonIncreasingStamp>), TumError> {
    let lines = read_tum_lines(path)?;
    let mut samples: Vec<TumSample> = Vec::with_capacity(lines.len());
    let mut non_increasing = Vec::new();
    for (line, sample) in lines {
        if let Some(prev) = samples.last() {
            if sample.time_s <= prev.time_s {
                non_increasing.push(NonIncreasingStamp {
                    line,
                    time_s: sample.time_s,
                    previous_s: prev.time_s,
                });
            }
        }
        samples.push(sample);
    }
    Ok((samples, non_increasing))
}

/// Pairs `(reference index, estimate index)` of poses at matching times, in evo's
/// `associate_trajectories(ref, est, max_diff, offset_2 = offset_s)` nearest-time way:
///
/// - The trajectory with fewer poses drives: each of its stamps (in order) is matched to
///   the nearest stamp of the other, if that is within `max_diff_s` (inclusive). On a tie
///   the earlier stamp wins. The estimate is the driver when both have as many poses.
/// - `offset_s` is added to the estimate's stamps (subtracted from the reference's when the
///   estimate drives, as evo does, so that boundary cases round the same way).
/// - Matches are not made unique: a pose of the denser trajectory may appear in several
///   pairs. Each pose of the sparser trajectory appears at most once.
/// - When the denser trajectory's (offset) stamps are not sorted, a linear nearest search
///   is used, as evo falls back to.
pub fn associate(
    reference: &[TumSample],
    estimate: &[TumSample],
    max_diff_s: f64,
    offset_s: f64,
) -> Vec<(usize, usize)> {
    let estimate_longer = estimate.len() > reference.len();
    let (short, long, offset) = if estimate_longer {
        (reference, estimate, offset_s)
    } else {
        (estimate, reference, -offset_s)
    };
    let stamps_1: Vec<f64> = short.iter().map(|s| s.time_s).collect();
    let stamps_2: Vec<f64> = long.iter().map(|s| s.time_s + offset).collect();
    let matches = matching_time_indices(&stamps_1, &stamps_2, max_diff_s);
    if estimate_longer {
        matches
    } else {
        matches.into_iter().map(|(e, r)| (r, e)).collect()
    }
}

/// Index pairs `(i1, i2)`: for each stamp of `stamps_1`, the nearest of `stamps_2` within
/// `max_diff`.
fn matching_time_indices(stamps_1: &[f64], stamps_2: &[f64], max_diff: f64) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    if stamps_2.is_empty() {
        return out;
    }
    let sorted = stamps_2.windows(2).all(|w| w[1] - w[0] >= 0.0);
    if !sorted {
        for (i1, &s1) in stamps_1.iter().enumerate() {
            // First index of the smallest difference (numpy argmin).
            let mut best = 0;
            let mut best_diff = (stamps_2[0] - s1).abs();
            for (i2, &s2) in stamps_2.iter().enumerate().skip(1) {
                let d = (s2 - s1).abs();
                if d < best_diff {
                    best = i2;
                    best_diff = d;
                }
            }
            if best_diff <= max_diff {
                out.push((i1, best));
            }
        }
        return out;
    }
    let first = stamps_2[0];
    let last = stamps_2[stamps_2.len() - 1];
    for (i1, &s1) in stamps_1.iter().enumerate() {
        if s1 < first - max_diff || s1 > last + max_diff {
            continue;
        }
        // The first stamp after s1 (numpy searchsorted side="right"), clamped to the last.
        let upper = stamps_2
            .partition_point(|&s| s <= s1)
            .min(stamps_2.len() - 1);
        let diff_upper = stamps_2[upper] - s1;
        let diff_lower = if upper > 0 {
            s1 - stamps_2[upper - 1]
        } else {
            f64::INFINITY
        };
        let best = if diff_upper <= max_diff && diff_upper < diff_lower {
            upper
        } else if diff_lower <= max_diff && diff_lower <= diff_upper {
            upper - 1
        } else {
            continue;
        };
        out.push((i1, best));
    }
    out
}

/// Least-squares similarity transform (Umeyama 1991) taking the points `from` onto `to`:
/// `to_i ~ scale * rotation * from_i + translation`. Without `with_scale` the scale is 1
/// (a rigid SE(3) fit). The rotation is proper (the reflection case is fixed by flipping the
/// smallest singular direction); the scale is `trace(D S) / var(from)` as in the paper.
///
/// Fails with fewer than 3 points, when the lengths differ, or when the points are collinear
/// or coincident (the cross-covariance has rank < 2, so a rotation about their line is not
/// determined).
pub fn umeyama(
    from: &[DVec3],
    to: &[DVec3],
    with_scale: bool,
) -> Result<(DMat3, DVec3, f64), ApeError> {
    if from.len() != to.len() {
        return Err(ApeError::LengthMismatch {
            from: from.len(),
            to: to.len(),
        });
    }
    let n = from.len();
    if n < 3 {
        return Err(ApeError::TooFewPairs {
            pairs: n,
            needed: 3,
        });
    }
    if from.iter().chain(to).any(|p| !p.is_finite()) {
        return Err(ApeError::NotFinite);
    }
    let v = |p: &DVec3| Vector3::new(p.x, p.y, p.z);
    let inv_n = 1.0 / n as f64;
    let mean_x = from.iter().map(v).sum::<Vector3<f64>>() * inv_n;
    let mean_y = to.iter().map(v).sum::<Vector3<f64>>() * inv_n;
    let mut sigma_x = 0.0;
    let mut outer_sum = Matrix3::<f64>::zeros();
    for (x, y) in from.iter().zip(to) {
        let dx = v(x) - mean_x;
        let dy = v(y) - mean_y;
        sigma_x += dx.norm_squared();
        outer_sum += dy * dx.transpose();
    }
    sigma_x *= inv_n;
    let cov_xy = outer_sum * inv_n;

    // Singular values in descending order, so that the reflection fix flips the smallest.
    // Through a dynamic matrix on purpose: nalgebra's special path for `Matrix3` goes
    // through the eigen-decomposition of `M^T M`, which loses half the digits of small
    // singular values; the general Golub-Kahan path is accurate like LAPACK's (numpy's).
    let svd = DMatrix::from_column_slice(3, 3, cov_xy.as_slice()).svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        unreachable!("svd(true, true) computes both U and V^T");
    };
    let u = Matrix3::from_column_slice(u.as_slice());
    let v_t = Matrix3::from_column_slice(v_t.as_slice());
    let d = [
        svd.singular_values[0],
        svd.singular_values[1],
        svd.singular_values[2],
    ];
    debug_assert!(d[0] >= d[1] && d[1] >= d[2]);
    // evo's test: fewer than m - 1 = 2 singular values above machine epsilon. Also treat
    // a second singular value at rounding level of the first as zero: exactly collinear
    // points come out of the SVD with such noise instead of 0.
    let above_eps = d.iter().filter(|&&s| s > f64::EPSILON).count();
    if above_eps < 2 || d[1] <= 64.0 * f64::EPSILON * d[0] {
        return Err(ApeError::Degenerate { singular_values: d });
    }
    let mut s = Matrix3::<f64>::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * v_t;
    let c = if with_scale {
        (d[0] * s[(0, 0)] + d[1] * s[(1, 1)] + d[2] * s[(2, 2)]) / sigma_x
    } else {
        1.0
    };
    let t = mean_y - c * (r * mean_x);
    let rotation = DMat3::from_cols_slice(r.as_slice());
    Ok((rotation, DVec3::new(t[0], t[1], t[2]), c))
}

/// APE (translation part) of `estimate` against `reference`: [`associate`] with
/// `max_diff_s` / `offset_s`, align the matched estimate positions to the reference ones as
/// `alignment` says, and take the statistics of the position errors.
pub fn ape(
    reference: &[TumSample],
    estimate: &[TumSample],
    alignment: Alignment,
    max_diff_s: f64,
    offset_s: f64,
) -> Result<ApeResult, ApeError> {
    if reference.is_empty() {
        return Err(ApeError::Empty("reference"));
    }
    if estimate.is_empty() {
        return Err(ApeError::Empty("estimate"));
    }
    let pairs = associate(reference, estimate, max_diff_s, offset_s);
    if pairs.is_empty() {
        let span = |t: &[TumSample]| (t[0].time_s, t[t.len() - 1].time_s);
        return Err(ApeError::NoPairs {
            max_diff_s,
            offset_s,
            reference_span: span(reference),
            estimate_span: span(estimate),
        });
    }
    let ref_positions: Vec<DVec3> = pairs.iter().map(|&(r, _)| reference[r].position).collect();
    let mut est_positions: Vec<DVec3> = pairs.iter().map(|&(_, e)| estimate[e].position).collect();
    let mut scale = 1.0;
    if alignment != Alignment::None {
        if pairs.len() < 3 {
            return Err(ApeError::TooFewPairs {
                pairs: pairs.len(),
                needed: 3,
            });
        }
        let (rotation, translation, s) =
            umeyama(&est_positions, &ref_positions, alignment == Alignment::Sim3)?;
        scale = s;
        // As evo: scale the positions first, then apply the rigid transform.
        for p in &mut est_positions {
            *p = rotation * (*p * s) + translation;
        }
    }
    let errors: Vec<f64> = est_positions
        .iter()
        .zip(&ref_positions)
        .map(|(e, r)| (*e - *r).length())
        .collect();
    let stats = Statistics::of(&errors);
    Ok(ApeResult {
        pairs: pairs.len(),
        alignment,
        scale,
        rmse: stats.rmse,
        mean: stats.mean,
        median: stats.median,
        std: stats.std,
        min: stats.min,
        max: stats.max,
        sse: stats.sse,
        per_pair: pairs
            .iter()
            .zip(&est_positions)
            .zip(&errors)
            .map(|((&(r, e), p), err)| (r, e, *p, *err))
            .collect(),
    })
}

struct Statistics {
    rmse: f64,
    mean: f64,
    median: f64,
    std: f64,
    min: f64,
    max: f64,
    sse: f64,
}

impl Statistics {
    /// The statistics of a non-empty list of errors, as numpy computes them.
    fn of(errors: &[f64]) -> Self {
        let n = errors.len() as f64;
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / n;
        let var = errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n;
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mid = sorted.len() / 2;
        let median = if sorted.len() % 2 == 1 {
            sorted[mid]
        } else {
            (sorted[mid - 1] + sorted[mid]) / 2.0
        };
        Self {
            rmse: (sse / n).sqrt(),
            mean,
            median,
            std: var.sqrt(),
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            sse,
        }
    }
}

/// SE(3)-aligned APE as evo computes it; a straight flight, for which Umeyama is
/// ill-conditioned, is aligned by its first pose instead (evo's `--align_origin`). Returns
/// the result and which alignment was used ("se3", "origin", or "none" without poses).
pub fn ape_se3_or_origin(
    reference: &[TumSample],
    estimate: &[TumSample],
) -> (Option<ApeResult>, &'static str) {
    if let Ok(r) = ape(reference, estimate, Alignment::Se3, 0.01, 0.0) {
        return (Some(r), "se3");
    }
    match ape_origin_aligned(reference, estimate) {
        Some(r) => (Some(r), "origin"),
        None => (None, "none"),
    }
}

/// APE with the estimate aligned at its first pose onto the reference pose nearest in time
/// (evo's `--align_origin`, with stamps matched within 10 ms). `None` without poses.
pub fn ape_origin_aligned(reference: &[TumSample], estimate: &[TumSample]) -> Option<ApeResult> {
    let e0 = estimate.first()?;
    let r0 = reference.iter().min_by(|a, b| {
        (a.time_s - e0.time_s)
            .abs()
            .total_cmp(&(b.time_s - e0.time_s).abs())
    })?;
    // world_from_estimate = reference0 * estimate0^-1
    let rotation = r0.orientation * e0.orientation.inverse();
    let translation = r0.position - rotation * e0.position;
    let aligned: Vec<TumSample> = estimate
        .iter()
        .map(|s| TumSample {
            time_s: s.time_s,
            position: rotation * s.position + translation,
            orientation: rotation * s.orientation,
        })
        .collect();
    ape(reference, &aligned, Alignment::None, 0.01, 0.0).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn sample(time_s: f64, position: DVec3) -> TumSample {
        TumSample {
            time_s,
            position,
            orientation: DQuat::IDENTITY,
        }
    }

    fn at_times(times: &[f64]) -> Vec<TumSample> {
        times.iter().map(|&t| sample(t, DVec3::ZERO)).collect()
    }

    /// A wiggly 3-D path, nowhere near collinear.
    fn path(n: usize) -> Vec<TumSample> {
        (0..n)
            .map(|i| {
                let t = i as f64 * 0.1;
                sample(
                    100.0 + t,
                    DVec3::new(2.0 * t.cos() + 0.3 * t, 1.5 * (0.7 * t).sin(), 0.2 * t * t),
                )
            })
            .collect()
    }

    fn max_abs_diff(a: DMat3, b: DMat3) -> f64 {
        a.to_cols_array()
            .iter()
            .zip(b.to_cols_array())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn umeyama_recovers_a_known_similarity_transform() {
        let from: Vec<DVec3> = path(50).iter().map(|s| s.position).collect();
        let rotation = DMat3::from_quat(DQuat::from_euler(glam::EulerRot::ZYX, 0.8, -0.4, 2.9));
        let translation = DVec3::new(3.0, -7.5, 0.25);
        for (with_scale, scale) in [(true, 2.75), (false, 1.0), (true, 0.3)] {
            let to: Vec<DVec3> = from
                .iter()
                .map(|&p| rotation * (p * scale) + translation)
                .collect();
            let (r, t, s) = umeyama(&from, &to, with_scale).expect("umeyama");
            assert!(max_abs_diff(r, rotation) < 1e-12, "{r:?} vs {rotation:?}");
            assert!((t - translation).abs().max_element() < 1e-12, "{t:?}");
            assert!((s - scale).abs() < 1e-12, "{s} vs {scale}");
            assert!((r.determinant() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn umeyama_returns_a_rotation_for_mirrored_points() {
        // The best orthogonal map onto a mirror image is a reflection; Umeyama's fix gives
        // the best proper rotation instead.
        let from: Vec<DVec3> = path(40).iter().map(|s| s.position).collect();
        let to: Vec<DVec3> = from.iter().map(|p| DVec3::new(p.x, p.y, -p.z)).collect();
        let (r, _, _) = umeyama(&from, &to, true).expect("umeyama");
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!(max_abs_diff(r * r.transpose(), DMat3::IDENTITY) < 1e-12);
    }

    #[test]
    fn umeyama_rejects_collinear_coincident_and_too_few_points() {
        let line: Vec<DVec3> = (0..20)
            .map(|i| DVec3::new(1.0, 2.0, 3.0) + DVec3::new(0.3, -0.2, 0.9) * i as f64)
            .collect();
        assert!(matches!(
            umeyama(&line, &line, false),
            Err(ApeError::Degenerate { .. })
        ));
        let point = vec![DVec3::splat(1.0); 5];
        assert!(matches!(
            umeyama(&point, &point, true),
            Err(ApeError::Degenerate { .. })
        ));
        let two = &line[..2];
        assert_eq!(
            umeyama(two, two, false),
            Err(ApeError::TooFewPairs {
                pairs: 2,
                needed: 3
            })
        );
        assert!(matches!(
            umeyama(&line[..4], &line[..5], false),
            Err(ApeError::LengthMismatch { from: 4, to: 5 })
        ));
    }

    #[test]
    fn a_rigidly_moved_copy_has_zero_ape_with_se3_and_sim3_but_not_without() {
        let reference = path(200);
        let rotation = DQuat::from_euler(glam::EulerRot::ZYX, -1.2, 0.3, 0.1);
        let moved: Vec<TumSample> = reference
            .iter()
            .map(|s| sample(s.time_s, rotation * s.position + DVec3::new(4.0, 1.0, -2.0)))
            .collect();
        let se3 = ape(&reference, &moved, Alignment::Se3, 0.01, 0.0).expect("se3");
        assert_eq!(se3.pairs, 200);
        assert!(se3.rmse < 1e-12 && se3.max < 1e-12, "{se3:?}");
        assert_eq!(se3.scale, 1.0);
        let sim3 = ape(&reference, &moved, Alignment::Sim3, 0.01, 0.0).expect("sim3");
        assert!(sim3.rmse < 1e-12, "{sim3:?}");
        assert!((sim3.scale - 1.0).abs() < 1e-12);
        let none = ape(&reference, &moved, Alignment::None, 0.01, 0.0).expect("none");
        assert!(none.rmse > 1.0 && none.min > 0.0, "{none:?}");
        assert_eq!(none.alignment, Alignment::None);
    }

    #[test]
    fn a_scaled_copy_needs_sim3() {
        let reference = path(100);
        let scaled: Vec<TumSample> = reference
            .iter()
            .map(|s| sample(s.time_s, s.position * 0.5))
            .collect();
        let sim3 = ape(&reference, &scaled, Alignment::Sim3, 0.01, 0.0).expect("sim3");
        assert!(
            sim3.rmse < 1e-12 && (sim3.scale - 2.0).abs() < 1e-12,
            "{sim3:?}"
        );
        let se3 = ape(&reference, &scaled, Alignment::Se3, 0.01, 0.0).expect("se3");
        assert!(se3.rmse > 0.1, "{se3:?}");
    }

    #[test]
    fn statistics_are_numpys() {
        let s = Statistics::of(&[3.0, 1.0, 4.0, 2.0]);
        assert_eq!(s.median, 2.5);
        assert_eq!(s.mean, 2.5);
        assert_eq!(s.sse, 30.0);
        assert_eq!(s.rmse, 7.5f64.sqrt());
        assert_eq!(s.std, 1.25f64.sqrt());
        assert_eq!((s.min, s.max), (1.0, 4.0));
        assert_eq!(Statistics::of(&[5.0, 1.0, 2.0]).median, 2.0);
    }

    #[test]
    fn association_matches_within_max_diff_inclusive() {
        // Binary-exact stamps, so the boundary is exact.
        let reference = at_times(&[0.0, 1.0, 2.0, 3.0, 4.0]);
        let estimate = at_times(&[0.25, 2.5, 3.75]);
        // The estimate (fewer poses) drives; 2.5 ties between 2 and 3: the earlier wins.
        assert_eq!(
            associate(&reference, &estimate, 0.5, 0.0),
            vec![(0, 0), (2, 1), (4, 2)]
        );
        // 0.25 is exactly max_diff away from 0.0 and kept; 2.5 is 0.5 away from both.
        assert_eq!(
            associate(&reference, &estimate, 0.25, 0.0),
            vec![(0, 0), (4, 2)]
        );
        assert_eq!(associate(&reference, &estimate, 0.125, 0.0), vec![]);
        // Beyond the ends.
        let outside = at_times(&[-0.5, 4.5]);
        assert_eq!(
            associate(&reference, &outside, 0.5, 0.0),
            vec![(0, 0), (4, 1)]
        );
        assert_eq!(associate(&reference, &outside, 0.25, 0.0), vec![]);
    }

    #[test]
    fn association_applies_the_offset_to_the_estimate() {
        let reference = at_times(&[10.0, 11.0, 12.0, 13.0]);
        let estimate = at_times(&[0.0, 1.0, 2.0]);
        assert_eq!(associate(&reference, &estimate, 0.01, 0.0), vec![]);
        assert_eq!(
            associate(&reference, &estimate, 0.01, 11.0),
            vec![(1, 0), (2, 1), (3, 2)]
        );
        // The same when the reference is the sparser one and drives.
        let dense_estimate = at_times(&[0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]);
        let sparse_reference = at_times(&[11.0, 12.0]);
        assert_eq!(
            associate(&sparse_reference, &dense_estimate, 0.01, 11.0),
            vec![(0, 0), (1, 2)]
        );
        assert_eq!(
            associate(&sparse_reference, &dense_estimate, 0.01, 10.0),
            vec![(0, 2), (1, 4)]
        );
    }

    #[test]
    fn association_keeps_duplicate_matches_of_the_denser_trajectory() {
        // evo does not make the matches unique: both 1.0 and 1.25 of the (driving) estimate
        // pair with reference 1.0.
        let reference = at_times(&[0.0, 1.0, 5.0, 9.0]);
        let estimate = at_times(&[1.0, 1.25, 9.0]);
        assert_eq!(
            associate(&reference, &estimate, 0.5, 0.0),
            vec![(1, 0), (1, 1), (3, 2)]
        );
        // The estimate drives when both have as many poses.
        let reference = at_times(&[0.0, 0.25, 5.0]);
        let estimate = at_times(&[0.125, 4.0, 6.0]);
        assert_eq!(associate(&reference, &estimate, 0.5, 0.0), vec![(0, 0)]);
        assert_eq!(
            associate(&reference, &estimate, 1.0, 0.0),
            vec![(0, 0), (2, 1), (2, 2)]
        );
    }

    #[test]
    fn no_pairs_names_both_spans() {
        let reference = at_times(&[0.0, 1.0, 2.0]);
        let estimate = at_times(&[5.0, 6.0, 7.0]);
        let e = ape(&reference, &estimate, Alignment::Se3, 0.01, 0.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "no pose pairs within 0.01 s: reference spans 0.000000..2.000000 s, \
             estimate spans 5.000000..7.000000 s"
        );
        let few = ape(&reference[..2], &reference[..2], Alignment::Se3, 0.01, 0.0);
        assert_eq!(
            few,
            Err(ApeError::TooFewPairs {
                pairs: 2,
                needed: 3
            })
        );
        assert_eq!(
            ape(&[], &reference, Alignment::None, 0.01, 0.0),
            Err(ApeError::Empty("reference"))
        );
    }
}
