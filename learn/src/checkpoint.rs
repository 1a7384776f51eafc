//! A training checkpoint: everything a resumed run needs to go on bit for bit (the policy,
//! log sigma, the critic, the three optimisers' moments, the generators, the counters).
//!
//! Format: the line `AEOS-CHECKPOINT 1`, one line of JSON metadata, then the payload as
//! little-endian f64s in the order of [`Checkpoint::arrays`]. The metadata holds the
//! payload's SHA-1, so that a truncated or altered file is refused by name.

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

const MAGIC: &str = "AEOS-CHECKPOINT 1";

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a checkpoint ({reason})")]
    Corrupt { path: String, reason: String },
}

/// The counters and generator states, and the lengths of the arrays that follow.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// What the run was started with (its settings, as text), so that a resume with other
    /// settings is refused.
    pub run: String,
    pub updates: u64,
    pub env_steps: u64,
    pub log_sigma: f64,
    pub adam_steps: [u64; 3],
    pub learner_rng: u64,
    pub actor_rngs: Vec<(u64, u64)>,
    pub lengths: Vec<usize>,
    pub payload_sha1: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    pub meta: CheckpointMeta,
    /// Policy parameters, critic parameters, then the (first, second) moments of the
    /// policy's, log sigma's and the critic's optimisers.
    pub arrays: Vec<Vec<f64>>,
}

/// Where [`Checkpoint::save`] keeps the checkpoint it replaced: `checkpoint.previous.bin`
/// beside `checkpoint.bin`.
pub fn previous_path(path: &Path) -> std::path::PathBuf {
    let stem = path
        .file_stem()
        .map_or("checkpoint".into(), |s| s.to_string_lossy());
    path.with_file_name(format!("{stem}.previous.bin"))
}

impl Checkpoint {
    /// Writes to a temporary file beside `path` and renames it into place, so that an
    /// interrupted write never replaces a good checkpoint; the checkpoint it replaces is
    /// kept as [`previous_path`] (linked there first, so `path` is never missing).
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        let io = |source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        };
        let mut payload = Vec::with_capacity(self.arrays.iter().map(|a| a.len() * 8).sum());
        for array in &self.arrays {
            for v in array {
                payload.extend_from_slice(&v.to_le_bytes());
            }
        }
        let mut meta = self.meta.clone();
        meta.lengths = self.arrays.iter().map(Vec::len).collect();
        meta.payload_sha1 = sha1_smol::Sha1::from(&payload).digest().to_string();
        let header = serde_json::to_string(&meta).map_err(|e| io(std::io::Error::other(e)))?;
        let partial = path.with_extension("partial");
        let mut file = std::fs::File::create(&partial).map_err(io)?;
        file.write_all(format!("{MAGIC}\n{header}\n").as_bytes())
            .map_err(io)?;
        file.write_all(&payload).map_err(io)?;
        file.sync_all().map_err(io)?;
        if path.is_file() {
            let previous = previous_path(path);
            let link = previous.with_extension("partial");
            let _ = std::fs::remove_file(&link);
            std::fs::hard_link(path, &link).map_err(io)?;
            std::fs::rename(&link, &previous).map_err(io)?;
        }
        std::fs::rename(&partial, path).map_err(io)
    }

    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        let name = path.display().to_string();
        let corrupt = |reason: String| CheckpointError::Corrupt {
            path: name.clone(),
            reason,
        };
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
            path: name.clone(),
            source,
        })?;
        let mut lines = bytes.splitn(3, |&b| b == b'\n');
        if lines.next() != Some(MAGIC.as_bytes()) {
            return Err(corrupt(format!("it does not start with {MAGIC:?}")));
        }
        let header = lines
            .next()
            .ok_or_else(|| corrupt("no metadata line".into()))?;
        let meta: CheckpointMeta =
            serde_json::from_slice(header).map_err(|e| corrupt(format!("metadata: {e}")))?;
        let payload = lines.next().unwrap_or(&[]);
        let expected: usize = meta.lengths.iter().sum::<usize>() * 8;
        if payload.len() != expected {
            return Err(corrupt(format!(
                "{} payload bytes, the metadata says {expected} (truncated?)",
                payload.len()
            )));
        }
        let digest = sha1_smol::Sha1::from(payload).digest().to_string();
        if digest != meta.payload_sha1 {
            return Err(corrupt(format!(
                "payload SHA-1 {digest}, the metadata says {}",
                meta.payload_sha1
            )));
        }
        let mut values = payload
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]));
        let arrays = meta
            .lengths
            .iter()
            .map(|&n| values.by_ref().take(n).collect())
            .collect();
        Ok(Self { meta, arrays })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> Checkpoint {
        Checkpoint {
            meta: CheckpointMeta {
                run: "test".into(),
                updates: 3,
                env_steps: 1200,
                log_sigma: -0.25,
                adam_steps: [30, 30, 30],
                learner_rng: 99,
                actor_rngs: vec![(1, 2), (3, 4)],
                lengths: vec![],
                payload_sha1: String::new(),
            },
            arrays: vec![vec![1.0, -2.5], vec![], vec![f64::MIN_POSITIVE, 7.0, 8.0]],
        }
    }

    #[test]
    fn a_checkpoint_comes_back_exactly() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("c.ckpt");
        let c = example();
        c.save(&path).expect("save");
        let back = Checkpoint::load(&path).expect("load");
        assert_eq!(back.arrays, c.arrays);
        assert_eq!(back.meta.updates, 3);
        assert_eq!(back.meta.actor_rngs, vec![(1, 2), (3, 4)]);
    }

    #[test]
    fn a_truncated_or_altered_checkpoint_is_refused_by_name() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("c.ckpt");
        example().save(&path).expect("save");
        let bytes = std::fs::read(&path).expect("read");
        std::fs::write(&path, &bytes[..bytes.len() - 3]).expect("truncate");
        let e = Checkpoint::load(&path).expect_err("truncated").to_string();
        assert!(e.contains("c.ckpt") && e.contains("truncated"), "{e}");
        let mut altered = bytes.clone();
        let last = altered.len() - 1;
        altered[last] ^= 1;
        std::fs::write(&path, &altered).expect("alter");
        let e = Checkpoint::load(&path).expect_err("altered").to_string();
        assert!(e.contains("SHA-1"), "{e}");
        std::fs::write(&path, b"hello\n").expect("garbage");
        assert!(Checkpoint::load(&path).is_err());
    }
}
