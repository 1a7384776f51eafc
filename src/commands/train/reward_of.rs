//! `aeos train --reward-of POLICIES`: the reward that reference policies get over the same
//! episode windows as the learner (same scenes, windows, noise seeds and realism), with the
//! odometry error at each window's end beside it. It answers whether the reward can tell
//! the policies apart, and whether it ranks them as the error does, before a run is spent
//! on it.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use aeos_controller::Policy;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

use crate::commands::eval::jobs::SceneRef;
use crate::commands::eval::settings::EvalSettings;
use crate::onboard_config::OnboardConfig;

/// What one episode of one reference policy gave.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EpisodeOutcome {
    pub steps: u64,
    /// Per step: the reward and its two terms.
    pub reward: f64,
    pub exploration: f64,
    pub odometry: f64,
    /// Mean of the 2 s RTE over the steps that had one, m.
    pub rte_m: Option<f64>,
    /// |estimate - truth| at the window's end, m.
    pub end_error_m: Option<f64>,
    pub mean_abs_action: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PolicyRewards {
    pub scene: String,
    pub policy: String,
    pub episodes: Vec<EpisodeOutcome>,
}

pub struct Probe<'a> {
    pub onboard: &'a OnboardConfig,
    pub settings: &'a EvalSettings,
    pub sensor: &'a aeos_types::SensorModel,
    pub episode_s: f64,
    pub seed: u64,
    pub episodes: usize,
}

pub fn parse_policies(names: &[String]) -> anyhow::Result<Vec<Policy>> {
    names
        .iter()
        .map(|n| {
            n.parse::<Policy>()
                .with_context(|| format!("--reward-of {n:?}"))
        })
        .collect()
}

/// Flies every (scene, policy) pair's episodes, two pairs at a time, and writes
/// `reward-of.md` and `reward-of.json` into `out`.
pub fn run(
    probe: &Probe<'_>,
    scenes: &[SceneRef],
    policies: &[Policy],
    out: &Path,
) -> anyhow::Result<Vec<PolicyRewards>> {
    if probe.episodes == 0 {
        anyhow::bail!("--episodes must be at least 1");
    }
    let mut loaded = Vec::new();
    for scene_ref in scenes {
        let (scene, trajectory) = scene_ref.load(&probe.settings.protocol)?;
        loaded.push((scene, trajectory));
    }
    let pairs: Vec<(usize, Policy)> = (0..scenes.len())
        .flat_map(|s| policies.iter().map(move |&p| (s, p)))
        .collect();
    let bar = ProgressBar::new((pairs.len() * probe.episodes) as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{bar:30}] {pos}/{len} episodes ({elapsed} elapsed, ETA {eta})",
        )?
        .progress_chars("=> "),
    );
    let results: Vec<anyhow::Result<PolicyRewards>> = pairs
        .par_iter()
        .map(|&(index, policy)| {
            let (scene, trajectory) = &loaded[index];
            fly_pair(
                probe,
                Arc::clone(scene),
                trajectory.clone(),
                index,
                policy,
                &bar,
            )
        })
        .collect();
    bar.finish_and_clear();
    let results = results.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    let json = serde_json::to_string_pretty(&results)?;
    std::fs::write(out.join("reward-of.json"), json)
        .with_context(|| format!("cannot write {}", out.join("reward-of.json").display()))?;
    let table = table(&results, probe);
    std::fs::write(out.join("reward-of.md"), &table)
        .with_context(|| format!("cannot write {}", out.join("reward-of.md").display()))?;
    println!("{table}");
    Ok(results)
}

fn fly_pair(
    probe: &Probe<'_>,
    scene: Arc<aeos_sim::scene::Scene>,
    trajectory: aeos_sim::motion::Trajectory,
    index: usize,
    policy: Policy,
    bar: &ProgressBar,
) -> anyhow::Result<PolicyRewards> {
    let name = scene.name.clone();
    let mut actor = super::actor(
        probe.onboard,
        probe.settings,
        probe.sensor,
        scene,
        trajectory,
        super::Windows::Training {
            episode_s: probe.episode_s,
        },
        probe.seed,
        index as u64,
        policy,
    )?;
    let env = &mut actor.env;
    let mut episodes = Vec::with_capacity(probe.episodes);
    for _ in 0..probe.episodes {
        env.reset()
            .with_context(|| format!("{name}, {policy}: episode start"))?;
        let mut sums = [0.0; 4];
        let (mut rte_sum, mut rte_n, mut steps) = (0.0, 0u64, 0u64);
        loop {
            let step = env
                .step_with_own_policy()
                .with_context(|| format!("{name}, {policy}: episode step"))?;
            steps += 1;
            sums[0] += step.reward.total;
            sums[1] += step.reward.exploration;
            sums[2] += step.reward.odometry;
            sums[3] += env.last_command().unwrap_or(0.0).abs();
            if let Some(rte) = step.reward.rte_m {
                rte_sum += rte;
                rte_n += 1;
            }
            if step.done || step.observation.is_none() {
                break;
            }
        }
        let n = steps.max(1) as f64;
        episodes.push(EpisodeOutcome {
            steps,
            reward: sums[0] / n,
            exploration: sums[1] / n,
            odometry: sums[2] / n,
            rte_m: (rte_n > 0).then(|| rte_sum / rte_n as f64),
            end_error_m: env.position_error_m(),
            mean_abs_action: sums[3] / n,
        });
        bar.inc(1);
    }
    Ok(PolicyRewards {
        scene: name,
        policy: policy.name().to_string(),
        episodes,
    })
}

/// The evaluation's mean and sample sd, NaN for no values (printed as such).
fn mean_sd(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let values: Vec<f64> = values.collect();
    crate::commands::eval::tables::mean_sd(&values).unwrap_or((f64::NAN, f64::NAN))
}

/// Spearman's rank correlation over the pairs (ties get their mean rank).
fn rank_correlation(pairs: &[(f64, f64)]) -> Option<f64> {
    fn ranks(values: &[f64]) -> Vec<f64> {
        let mut order: Vec<usize> = (0..values.len()).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        let mut ranks = vec![0.0; values.len()];
        let mut i = 0;
        while i < order.len() {
            let mut j = i;
            while j + 1 < order.len() && values[order[j + 1]] == values[order[i]] {
                j += 1;
            }
            for &k in &order[i..=j] {
                ranks[k] = (i + j) as f64 / 2.0;
            }
            i = j + 1;
        }
        ranks
    }
    if pairs.len() < 3 {
        return None;
    }
    let a = ranks(&pairs.iter().map(|p| p.0).collect::<Vec<_>>());
    let b = ranks(&pairs.iter().map(|p| p.1).collect::<Vec<_>>());
    let (ma, mb) = (
        a.iter().sum::<f64>() / a.len() as f64,
        b.iter().sum::<f64>() / b.len() as f64,
    );
    let cov: f64 = a.iter().zip(&b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    (va > 0.0 && vb > 0.0).then(|| cov / (va * vb).sqrt())
}

fn table(results: &[PolicyRewards], probe: &Probe<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# The reward of reference policies over the training windows\n\n\
         {} episodes of {} s per scene and policy, the same windows and noise seeds for every \
         policy (training seed {}), sensor {}, the evaluation's realism. Per step: mean ± sd \
         over the episodes. End error: |estimate - truth| at the window's end.\n",
        probe.episodes, probe.episode_s, probe.seed, probe.sensor.name
    );
    let _ = writeln!(
        s,
        "| scene | policy | reward | exploration | odometry | RTE 2 s, m | end error, m | mean abs speed, rad/s |\n|---|---|---:|---:|---:|---:|---:|---:|"
    );
    for r in results {
        let (reward, reward_sd) = mean_sd(r.episodes.iter().map(|e| e.reward));
        let (exp, exp_sd) = mean_sd(r.episodes.iter().map(|e| e.exploration));
        let (odo, odo_sd) = mean_sd(r.episodes.iter().map(|e| e.odometry));
        let (rte, rte_sd) = mean_sd(r.episodes.iter().filter_map(|e| e.rte_m));
        let (end, end_sd) = mean_sd(r.episodes.iter().filter_map(|e| e.end_error_m));
        let (speed, _) = mean_sd(r.episodes.iter().map(|e| e.mean_abs_action));
        let _ = writeln!(
            s,
            "| {} | {} | {reward:.4} ± {reward_sd:.4} | {exp:.4} ± {exp_sd:.4} | {odo:.4} ± {odo_sd:.4} | {rte:.4} ± {rte_sd:.4} | {end:.3} ± {end_sd:.3} | {speed:.2} |",
            r.scene, r.policy
        );
    }
    let _ = writeln!(
        s,
        "\nWithin each scene, over its episodes (the same windows for every policy): the spread \
         of the reward between policies against its spread between windows, and whether the \
         reward ranks the (policy, window) pairs as the end error does (Spearman's rho between \
         reward and -error; 1: the same order).\n\n\
         | scene | reward range between policies | sd between windows | ratio | rank correlation of reward with -end error |\n|---|---:|---:|---:|---:|"
    );
    let mut scenes: Vec<&str> = results.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    for scene in scenes {
        let rows: Vec<&PolicyRewards> = results.iter().filter(|r| r.scene == scene).collect();
        let means: Vec<f64> = rows
            .iter()
            .map(|r| mean_sd(r.episodes.iter().map(|e| e.reward)).0)
            .collect();
        let range = means.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - means.iter().copied().fold(f64::INFINITY, f64::min);
        let episodes = rows.iter().map(|r| r.episodes.len()).min().unwrap_or(0);
        let window_sd =
            mean_sd((0..episodes).map(|k| {
                rows.iter().map(|r| r.episodes[k].reward).sum::<f64>() / rows.len() as f64
            }))
            .1;
        let pairs: Vec<(f64, f64)> = rows
            .iter()
            .flat_map(|r| r.episodes.iter())
            .filter_map(|e| e.end_error_m.map(|err| (e.reward, -err)))
            .collect();
        let rho = rank_correlation(&pairs).map_or("n/a".to_string(), |v| format!("{v:.2}"));
        // A training part no longer than an episode has one window: every episode is it.
        let ratio = if window_sd > 1e-9 {
            format!("{:.2}", range / window_sd)
        } else {
            "one window".to_string()
        };
        let _ = writeln!(
            s,
            "| {scene} | {range:.4} | {window_sd:.4} | {ratio} | {rho} |"
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::rank_correlation;

    #[test]
    fn rank_correlation_is_one_for_the_same_order_and_minus_one_for_the_reverse() {
        let same = [(1.0, 10.0), (2.0, 20.0), (3.0, 25.0), (4.0, 100.0)];
        assert!((rank_correlation(&same).unwrap() - 1.0).abs() < 1e-12);
        let reverse = [(1.0, 4.0), (2.0, 3.0), (3.0, 2.0), (4.0, 1.0)];
        assert!((rank_correlation(&reverse).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(rank_correlation(&same[..2]), None);
        assert_eq!(
            rank_correlation(&[(1.0, 1.0), (1.0, 2.0), (1.0, 3.0)]),
            None
        );
    }
}
