//! Relative translation error (RTE): the drift of an estimate over windows of fixed time or
//! fixed distance travelled, as evo's `evo_rpe` computes its translation part.
//!
//! The poses are first matched by time ([`associate`], within `max_diff_s`). For each pair
//! *i* and the first later pair *j* at least `window` away (in seconds, or in metres of
//! reference path), the error is the translation of
//! `(ref_i⁻¹ ref_j)⁻¹ (est_i⁻¹ est_j)`, the estimate's relative motion against the truth's.
//! No alignment is needed: relative motions are frame-free.

use aeos_sim::motion::TumSample;
use aeos_types::RigidTransform;
use serde::Serialize;

use crate::ape::associate;

/// How the window between the two poses of a relative error is measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Window {
    Seconds(f64),
    /// Metres travelled along the reference.
    Metres(f64),
}

/// RTE statistics in metres over the windows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RteResult {
    pub windows: usize,
    pub rmse: f64,
    pub mean: f64,
    pub max: f64,
}

/// RTE over `window`; `None` when no window fits in the matched poses.
pub fn rte(
    reference: &[TumSample],
    estimate: &[TumSample],
    window: Window,
    max_diff_s: f64,
) -> Option<RteResult> {
    let pairs: Vec<(RigidTransform, RigidTransform, f64)> =
        associate(reference, estimate, max_diff_s, 0.0)
            .into_iter()
            .map(|(r, e)| (reference[r].pose(), estimate[e].pose(), reference[r].time_s))
            .collect();
    // Distance travelled along the reference up to each pair.
    let mut travelled = Vec::with_capacity(pairs.len());
    let mut total = 0.0;
    for (k, pair) in pairs.iter().enumerate() {
        if k > 0 {
            total += (pair.0.translation - pairs[k - 1].0.translation).length();
        }
        travelled.push(total);
    }
    // Within a nanosecond and a nanometre, so that stamp rounding does not lengthen a window
    // by a whole sample.
    let reached = |i: usize, j: usize| match window {
        Window::Seconds(s) => pairs[j].2 - pairs[i].2 >= s - 1e-9,
        Window::Metres(m) => travelled[j] - travelled[i] >= m - 1e-9,
    };
    let (mut sum_sq, mut sum, mut max, mut count) = (0.0, 0.0, 0.0f64, 0usize);
    let mut j = 0;
    for i in 0..pairs.len() {
        j = j.max(i + 1);
        while j < pairs.len() && !reached(i, j) {
            j += 1;
        }
        if j >= pairs.len() {
            break;
        }
        let (ref_i, est_i, _) = &pairs[i];
        let (ref_j, est_j, _) = &pairs[j];
        let truth = ref_i.inverse().compose(ref_j);
        let estimated = est_i.inverse().compose(est_j);
        let error = truth.inverse().compose(&estimated).translation.length();
        sum_sq += error * error;
        sum += error;
        max = max.max(error);
        count += 1;
    }
    (count > 0).then(|| RteResult {
        windows: count,
        rmse: (sum_sq / count as f64).sqrt(),
        mean: sum / count as f64,
        max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};

    fn straight(speed: f64, seconds: usize) -> Vec<TumSample> {
        (0..=seconds * 10)
            .map(|k| TumSample {
                time_s: k as f64 * 0.1,
                position: DVec3::new(speed * k as f64 * 0.1, 0.0, 0.0),
                orientation: DQuat::IDENTITY,
            })
            .collect()
    }

    #[test]
    fn an_exact_estimate_has_no_relative_error() {
        let truth = straight(2.0, 20);
        let r = rte(&truth, &truth, Window::Seconds(2.0), 0.01).unwrap();
        assert!(r.rmse < 1e-12);
        assert_eq!(r.windows, 181);
    }

    #[test]
    fn a_speed_error_shows_as_its_drift_over_the_window() {
        let truth = straight(2.0, 20);
        let estimate = straight(2.1, 20);
        // 0.1 m/s too fast: 0.2 m over every 2 s window, 0.5 m over every 10 m (5 s).
        let by_time = rte(&truth, &estimate, Window::Seconds(2.0), 0.01).unwrap();
        assert!((by_time.rmse - 0.2).abs() < 1e-9, "{by_time:?}");
        let by_distance = rte(&truth, &estimate, Window::Metres(10.0), 0.01).unwrap();
        assert!((by_distance.mean - 0.5).abs() < 1e-9, "{by_distance:?}");
    }

    #[test]
    fn a_constant_offset_is_not_drift() {
        let truth = straight(2.0, 20);
        let shifted: Vec<TumSample> = truth
            .iter()
            .map(|s| TumSample {
                position: s.position + DVec3::new(3.0, -1.0, 0.5),
                ..*s
            })
            .collect();
        let r = rte(&truth, &shifted, Window::Seconds(2.0), 0.01).unwrap();
        assert!(r.rmse < 1e-9);
    }

    #[test]
    fn too_short_a_flight_has_no_window() {
        let truth = straight(2.0, 1);
        assert_eq!(rte(&truth, &truth, Window::Metres(10.0), 0.01), None);
    }
}
