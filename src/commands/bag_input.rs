//! A ROS 2 bag where a flight log is expected: `aeos replay`, `aeos lio` and `aeos bench
//! latency` take one directly. It is imported on first use, with the topics found by type,
//! into a cache keyed on the bag's path, size and time of change; later uses read the cache.

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use aeos_replay::ros2::Bag;
use anyhow::Context;

use crate::commands::import_bag::{import, BagMappingArgs};

/// Bumped whenever the import changes what it writes, so that old cache entries are not used.
const IMPORT_VERSION: u32 = 1;

/// `path` itself when it is a flight log; the imported flight when it is a ROS 2 bag.
pub fn flight_path(path: &Path) -> anyhow::Result<PathBuf> {
    if !is_ros2_bag(path) {
        return Ok(path.to_path_buf());
    }
    let cached = cache_entry(path)?;
    if cached.is_file() {
        tracing::info!(
            "{}: a ROS 2 bag, imported before: {}",
            path.display(),
            cached.display()
        );
        return Ok(cached);
    }
    tracing::info!(
        "{}: a ROS 2 bag; importing it (topics by type; use `aeos import-bag` to choose them) into {}",
        path.display(),
        cached.display()
    );
    let partial = cached.with_extension("partial");
    let report = import(path, &BagMappingArgs::default(), &partial)?;
    if let Some(e) = &report.ended_by {
        tracing::warn!(
            "{}: the bag ended early ({e}); using what came before",
            path.display()
        );
    }
    std::fs::rename(&partial, &cached)
        .with_context(|| format!("cannot move {} to {}", partial.display(), cached.display()))?;
    Ok(cached)
}

/// A directory with `metadata.yaml`, or an MCAP file whose channels are all CDR.
fn is_ros2_bag(path: &Path) -> bool {
    if path.is_dir() {
        return path.join("metadata.yaml").is_file();
    }
    let Ok(bag) = Bag::open(path) else {
        return false;
    };
    bag.topics()
        .is_ok_and(|t| !t.is_empty() && t.iter().all(|t| t.encoding == "cdr"))
}

fn cache_entry(bag: &Path) -> anyhow::Result<PathBuf> {
    let canonical = bag
        .canonicalize()
        .with_context(|| format!("cannot resolve {}", bag.display()))?;
    let stamp_of = |p: &Path| -> anyhow::Result<String> {
        let m = std::fs::metadata(p).with_context(|| format!("cannot stat {}", p.display()))?;
        Ok(format!("{}:{}.{}", m.len(), m.mtime(), m.mtime_nsec()))
    };
    let mut key = format!("v{IMPORT_VERSION}\n{}\n", canonical.display());
    if canonical.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(&canonical)
            .with_context(|| format!("cannot list {}", canonical.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for e in entries {
            key += &format!("{} {}\n", e.display(), stamp_of(&e)?);
        }
    } else {
        key += &stamp_of(&canonical)?;
    }
    let dir = cache_dir()?;
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let digest = sha1_smol::Sha1::from(key).digest().to_string();
    Ok(dir.join(format!("{}.mcap", &digest[..16])))
}

/// `$AEOS_CACHE_DIR`, else `$XDG_CACHE_HOME/aeos/bags`, else `~/.cache/aeos/bags`.
fn cache_dir() -> anyhow::Result<PathBuf> {
    if let Some(dir) = std::env::var_os("AEOS_CACHE_DIR") {
        return Ok(PathBuf::from(dir));
    }
    if let Some(dir) = std::env::var_os("XDG_CACHE_HOME") {
        return Ok(PathBuf::from(dir).join("aeos/bags"));
    }
    let home = std::env::var_os("HOME")
        .context("no HOME, XDG_CACHE_HOME or AEOS_CACHE_DIR for the bag cache")?;
    Ok(PathBuf::from(home).join(".cache/aeos/bags"))
}
