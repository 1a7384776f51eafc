//! What a training run writes: `train.csv` (one row per update) and the weights with what
//! made them (`policy.ncm`, the controller's f32 format, and `policy.json`).

use std::io::Write;
use std::path::Path;

use aeos_learn::trainer::{Trainer, UpdateRecord};
use anyhow::Context;

pub const CSV_HEADER: &str = "update,env_steps,wall_s,steps_per_s,episodes,episode_reward,mean_reward,mean_exploration,mean_odometry,mean_abs_action,sigma,entropy,policy_loss,value_loss,approx_kl,clip_fraction,epochs,minibatches,stopped_early,learning_rate";

pub fn start_csv(path: &Path) -> anyhow::Result<()> {
    std::fs::write(path, format!("{CSV_HEADER}\n"))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Keeps the header and the rows of updates up to `updates` (those of the checkpoint a run
/// resumes from; later rows are flown again).
pub fn truncate_csv(path: &Path, updates: u64) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut kept = String::new();
    for (k, line) in text.lines().enumerate() {
        let update: Option<u64> = line.split(',').next().and_then(|c| c.parse().ok());
        if k == 0 || update.is_some_and(|u| u <= updates) {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    std::fs::write(path, kept).with_context(|| format!("cannot write {}", path.display()))
}

pub fn append_csv(
    path: &Path,
    row: &UpdateRecord,
    wall_s: f64,
    steps_per_s: f64,
) -> anyhow::Result<()> {
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(|| format!("cannot append to {}", path.display()))?;
    let s = &row.stats;
    let r = &row.rollout;
    writeln!(
        file,
        "{},{},{wall_s:.3},{steps_per_s:.1},{},{},{:.6},{:.6},{:.6},{:.4},{:.5},{:.5},{:.6},{:.6},{:.6},{:.4},{},{},{},{:.3e}",
        row.update,
        row.env_steps,
        r.episodes,
        r.mean_episode_reward.map_or(String::new(), |v| format!("{v:.4}")),
        r.mean_reward,
        r.mean_exploration,
        r.mean_odometry,
        r.mean_abs_action,
        row.sigma,
        s.entropy,
        s.policy_loss,
        s.value_loss,
        s.approx_kl,
        s.clip_fraction,
        s.epochs,
        s.minibatches,
        s.stopped_early,
        s.learning_rate,
    )
    .with_context(|| format!("cannot append to {}", path.display()))
}

/// The current policy as the controller loads it, in both forms, each recording its
/// provenance (the training's settings and their SHA-1, the steps, the commit), and
/// `policy.json` with that provenance and the files' SHA-1.
pub fn write_weights(out: &Path, trainer: &Trainer, run: &str) -> anyhow::Result<()> {
    let network = trainer
        .ppo
        .policy
        .network
        .to_cost_map(trainer.ppo.policy.mapping)?;
    let provenance = serde_json::json!({
        "training": run,
        "training_sha1": sha1_smol::Sha1::from(run).digest().to_string(),
        "updates": trainer.updates,
        "env_steps": trainer.env_steps,
        "log_sigma": trainer.ppo.policy.log_sigma,
        "feature_layout_version": aeos_controller::FEATURE_LAYOUT_VERSION,
        "commit": crate::commands::eval::jobs::code_version()?,
    });
    let text = serde_json::to_string_pretty(&provenance)?;
    let reference = out.join("policy.ncm");
    network.save_with_provenance(&reference, &text)?;
    let compact = out.join("policy.nc8");
    network.compact().save_with_provenance(&compact, &text)?;
    let sha1_of = |path: &Path| -> anyhow::Result<String> {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        Ok(sha1_smol::Sha1::from(&bytes).digest().to_string())
    };
    let mut meta = provenance;
    meta["weights"] = serde_json::json!({
        "policy.ncm": sha1_of(&reference)?,
        "policy.nc8": sha1_of(&compact)?,
    });
    let path = out.join("policy.json");
    std::fs::write(&path, serde_json::to_string_pretty(&meta)?)
        .with_context(|| format!("cannot write {}", path.display()))
}
