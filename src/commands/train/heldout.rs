//! The periodic held-out judgement of a training run: every `--heldout-every` updates (and
//! before the first), the policy's mean command flies the first `--heldout-s` of each
//! training scene's held-out part, and its APE goes into `heldout.csv`. It flies its own
//! environments on their own noise seeds and a copy of the policy, so the training's state,
//! and a resumed run's bits, do not depend on it.

use std::io::Write;
use std::path::Path;

use aeos_learn::heldout::{fly_mean, HeldOutFlight};
use aeos_learn::rollout::Actor;
use aeos_learn::trainer::Trainer;
use aeos_learn::GaussianMpcPolicy;
use anyhow::Context;
use indicatif::ProgressBar;
use rayon::prelude::*;

pub const CSV_HEADER: &str = "update,env_steps,scene,ape_m,end_error_m,mean_abs_action,steps";

pub struct HeldOutJudge {
    pub envs: Vec<(String, Actor)>,
    pub every: u64,
}

impl HeldOutJudge {
    pub fn due(&self, updates: u64) -> bool {
        self.every > 0 && !self.envs.is_empty() && updates.is_multiple_of(self.every)
    }

    /// Judges the trainer's policy now, into `csv`.
    pub fn record(
        &mut self,
        trainer: &Trainer,
        csv: &Path,
        bar: &ProgressBar,
    ) -> anyhow::Result<()> {
        if self.envs.is_empty() {
            return Ok(());
        }
        let flights = self.judge(&trainer.ppo.policy)?;
        append_csv(csv, trainer.updates, trainer.env_steps, &flights)?;
        let mean = flights.iter().map(|(_, f)| f.ape_m).sum::<f64>() / flights.len() as f64;
        bar.suspend(|| {
            tracing::info!(
                update = trainer.updates,
                "held-out APE, mean of {} scenes: {mean:.3} m",
                flights.len()
            )
        });
        Ok(())
    }

    /// Flies every scene's window with `policy`'s mean, the scenes in parallel.
    pub fn judge(
        &mut self,
        policy: &GaussianMpcPolicy,
    ) -> anyhow::Result<Vec<(String, HeldOutFlight)>> {
        self.envs
            .par_iter_mut()
            .map(|(scene, actor)| {
                let mut copy = policy.clone();
                let flight = fly_mean(&mut copy, &mut actor.env)
                    .with_context(|| format!("held-out judgement in {scene}"))?;
                Ok((scene.clone(), flight))
            })
            .collect()
    }
}

pub fn start_csv(path: &Path) -> anyhow::Result<()> {
    std::fs::write(path, format!("{CSV_HEADER}\n"))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The update of the last judgement kept in `path`, if any.
pub fn last_update(path: &Path) -> anyhow::Result<Option<u64>> {
    match std::fs::read_to_string(path) {
        Ok(text) => Ok(text
            .lines()
            .skip(1)
            .filter_map(|l| l.split(',').next()?.parse().ok())
            .max()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
    }
}

pub fn append_csv(
    path: &Path,
    update: u64,
    env_steps: u64,
    flights: &[(String, HeldOutFlight)],
) -> anyhow::Result<()> {
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    let mut rows = String::new();
    for (scene, f) in flights {
        rows.push_str(&format!(
            "{update},{env_steps},{scene},{:.6},{:.6},{:.4},{}\n",
            f.ape_m, f.end_error_m, f.mean_abs_action, f.steps
        ));
    }
    file.write_all(rows.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Mean APE over the scenes of each judgement: (env_steps, mean APE m), in update order.
pub fn mean_ape_by_update(path: &Path) -> anyhow::Result<Vec<(f64, f64)>> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let mut by_update: std::collections::BTreeMap<u64, (f64, f64, usize)> = Default::default();
    for line in text.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let parsed = (
            cells.first().and_then(|c| c.parse::<u64>().ok()),
            cells.get(1).and_then(|c| c.parse::<f64>().ok()),
            cells.get(3).and_then(|c| c.parse::<f64>().ok()),
        );
        if let (Some(update), Some(steps), Some(ape)) = parsed {
            let entry = by_update.entry(update).or_insert((steps, 0.0, 0));
            entry.1 += ape;
            entry.2 += 1;
        }
    }
    Ok(by_update
        .values()
        .map(|&(steps, sum, n)| (steps, sum / n as f64))
        .collect())
}
