//! The reward r = lambda_exp r_exp + lambda_lio r_lio (`../shared/PAPER.md`, "Training"),
//! each term bounded to [0, 1] so that neither drowns the other:
//!
//! - r_exp: the fraction of the scan's visible voxels that no earlier scan of the episode
//!   saw, divided by `exp_full` and capped at 1 (a scan that is `exp_full` new counts as
//!   fully exploring).
//! - r_lio: exp(-RTE / `rte_scale_m`), RTE the translation error of the estimate's motion
//!   over the last `rte_window_s` against the truth's. 1/RTE, the paper's term, is
//!   unbounded at millimetre errors; the exponential keeps its order (lower error, more
//!   reward), is 1 at a perfect estimate and fades out over `rte_scale_m`.

use std::collections::{HashSet, VecDeque};

use aeos_lio::voxel_map::FxBuildHasher;
use aeos_types::{Odometry, RegisteredScan};

/// Voxel keys with the LIO's hasher: std's SipHash took about 5 % of a training step, and
/// these keys come from the simulator, not from an adversary.
type VoxelSet = HashSet<[i32; 3], FxBuildHasher>;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardConfig {
    pub lambda_exp: f64,
    pub lambda_lio: f64,
    /// Edge of the exploration voxels, m.
    pub voxel_m: f64,
    pub exp_full: f64,
    pub rte_window_s: f64,
    pub rte_scale_m: f64,
}

impl Default for RewardConfig {
    /// Equal weights; 0.5 m voxels (the LIO map's resolution order); a scan 20 % new
    /// explores fully; RTE over 2 s (the evaluation's short window) fading over 0.2 m. Our
    /// choices, fixed before any training: the paper gives none of them.
    fn default() -> Self {
        Self {
            lambda_exp: 0.5,
            lambda_lio: 0.5,
            voxel_m: 0.5,
            exp_full: 0.2,
            rte_window_s: 2.0,
            rte_scale_m: 0.2,
        }
    }
}

/// One episode's memory: the voxels seen and the recent poses.
#[derive(Debug, Clone, Default)]
pub struct RewardState {
    seen: VoxelSet,
    in_scan: VoxelSet,
    /// (time ns, estimated position, true position), oldest first.
    poses: VecDeque<(u64, [f64; 3], [f64; 3])>,
    new_fraction: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardTerms {
    pub exploration: f64,
    pub odometry: f64,
    pub total: f64,
    /// The window's RTE, m (None until a window has passed).
    pub rte_m: Option<f64>,
}

impl RewardState {
    pub fn clear(&mut self) {
        self.seen.clear();
        self.in_scan.clear();
        self.poses.clear();
        self.new_fraction = None;
    }

    /// Counts the scan's voxels and which are new.
    pub fn add_scan(&mut self, scan: &RegisteredScan, voxel_m: f64) {
        self.in_scan.clear();
        let inv = 1.0 / voxel_m;
        for p in scan.points() {
            let key = [p.x, p.y, p.z].map(|c| (f64::from(c) * inv).floor() as i32);
            self.in_scan.insert(key);
        }
        let new = self
            .in_scan
            .iter()
            .filter(|key| !self.seen.contains(*key))
            .count();
        self.new_fraction =
            (!self.in_scan.is_empty()).then(|| new as f64 / self.in_scan.len() as f64);
        self.seen.extend(self.in_scan.iter().copied());
    }

    /// Pairs the estimate with the truth at the same period's end.
    pub fn add_pose(&mut self, odometry: &Odometry, truth_position: [f64; 3], window_s: f64) {
        self.poses
            .push_back((odometry.time_ns, odometry.position, truth_position));
        let keep_ns = (window_s * 1e9) as u64;
        while let (Some(first), Some(last)) = (self.poses.front(), self.poses.back()) {
            if last.0.saturating_sub(first.0) > keep_ns && self.poses.len() > 2 {
                let second = self.poses[1].0;
                if last.0.saturating_sub(second) >= keep_ns {
                    self.poses.pop_front();
                    continue;
                }
            }
            break;
        }
    }

    /// The reward of the period just flown (then the scan's share is used up).
    pub fn take(&mut self, config: &RewardConfig) -> RewardTerms {
        let exploration = self
            .new_fraction
            .take()
            .map_or(0.0, |f| (f / config.exp_full).min(1.0));
        let rte_m = match (self.poses.front(), self.poses.back()) {
            (Some(a), Some(b))
                if b.0.saturating_sub(a.0) as f64 >= 0.9 * config.rte_window_s * 1e9 =>
            {
                let moved = |from: [f64; 3], to: [f64; 3]| {
                    [to[0] - from[0], to[1] - from[1], to[2] - from[2]]
                };
                let (est, truth) = (moved(a.1, b.1), moved(a.2, b.2));
                Some(
                    ((est[0] - truth[0]).powi(2)
                        + (est[1] - truth[1]).powi(2)
                        + (est[2] - truth[2]).powi(2))
                    .sqrt(),
                )
            }
            _ => None,
        };
        let odometry = rte_m.map_or(1.0, |e| (-e / config.rte_scale_m).exp());
        RewardTerms {
            exploration,
            odometry,
            total: config.lambda_exp * exploration + config.lambda_lio * odometry,
            rte_m,
        }
    }
}
