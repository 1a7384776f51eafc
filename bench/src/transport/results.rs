//! The latencies the peer hands back through a file: the magic `AEOSHOP1`, the messages
//! received, the count n, then n latencies in nanoseconds, all `u64` little-endian; or
//! `AEOSERR1` and the peer's error message.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use hdrhistogram::Histogram;

use super::{BenchError, Transport};

/// Largest latency the histogram holds (larger ones are recorded as this).
pub(super) const HISTOGRAM_MAX_NS: u64 = 60_000_000_000;

const RESULT_MAGIC: &[u8; 8] = b"AEOSHOP1";
pub(super) const ERROR_MAGIC: &[u8; 8] = b"AEOSERR1";

/// The file the peer writes its latencies to, in the run's private directory.
pub(super) fn results_path(scratch: &Path, tag: &str, transport: Transport) -> PathBuf {
    scratch.join(format!("{tag}-{}.lat", transport.arg()))
}

/// A directory of the run's own, readable only by its user and under an unpredictable
/// name, for the peer's results and the socket: another local user can neither pre-create
/// nor replace them (fixed `/tmp` names could be).
pub(super) fn scratch_dir() -> io::Result<tempfile::TempDir> {
    use std::os::unix::fs::PermissionsExt;
    tempfile::Builder::new()
        .prefix("aeos-bench-")
        .permissions(fs::Permissions::from_mode(0o700))
        .tempdir()
}

#[derive(Debug, Clone, PartialEq)]
pub(super) struct PeerOutcome {
    /// Messages received, warm-up included.
    pub(super) received: u64,
    /// Latencies of the measured messages, in nanoseconds.
    pub(super) latencies: Vec<u64>,
}

impl PeerOutcome {
    pub(super) fn to_bytes(&self) -> Vec<u8> {
        let mut bytes = Vec::with_capacity(24 + 8 * self.latencies.len());
        bytes.extend_from_slice(RESULT_MAGIC);
        bytes.extend_from_slice(&self.received.to_le_bytes());
        bytes.extend_from_slice(&(self.latencies.len() as u64).to_le_bytes());
        for l in &self.latencies {
            bytes.extend_from_slice(&l.to_le_bytes());
        }
        bytes
    }

    fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let words: Vec<u64> = bytes
            .get(8..)
            .filter(|_| bytes.starts_with(RESULT_MAGIC))
            .ok_or_else(|| format!("does not start with {:?}", "AEOSHOP1"))?
            .chunks(8)
            .map(|c| {
                c.try_into()
                    .map(u64::from_le_bytes)
                    .map_err(|_| format!("{} bytes is not a whole number of u64", bytes.len()))
            })
            .collect::<Result<_, _>>()?;
        let [received, n, latencies @ ..] = words.as_slice() else {
            return Err(format!("only {} bytes", bytes.len()));
        };
        if latencies.len() as u64 != *n {
            return Err(format!(
                "announces {n} latencies but holds {}",
                latencies.len()
            ));
        }
        Ok(Self {
            received: *received,
            latencies: latencies.to_vec(),
        })
    }

    pub(super) fn histogram(&self, transport: Transport) -> Result<Histogram<u64>, BenchError> {
        if self.received == 0 || self.latencies.is_empty() {
            return Err(BenchError::NoMessages {
                transport,
                expected: self.received.max(1),
            });
        }
        let mut h = Histogram::<u64>::new_with_bounds(1, HISTOGRAM_MAX_NS, 3)
            .map_err(|e| BenchError::Config(format!("histogram: {e:?}")))?;
        for &l in &self.latencies {
            h.saturating_record(l);
        }
        Ok(h)
    }
}

pub(super) fn read_results(transport: Transport, path: &Path) -> Result<PeerOutcome, BenchError> {
    let bad = |reason: String| BenchError::Results {
        transport,
        path: path.to_path_buf(),
        reason,
    };
    let bytes = fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    PeerOutcome::from_bytes(&bytes).map_err(bad)
}

pub(super) fn read_peer_error(path: &Path) -> Option<String> {
    let bytes = fs::read(path).ok()?;
    let text = bytes.strip_prefix(ERROR_MAGIC.as_slice())?;
    Some(String::from_utf8_lossy(text).into_owned())
}

/// Writes `bytes` to `path` through a temporary file, so that a reader never sees half.
pub(super) fn write_atomically(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    fs::write(&tmp, bytes)?;
    fs::rename(&tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scratch_directory_is_the_users_alone() {
        use std::os::unix::fs::PermissionsExt;
        let a = scratch_dir().unwrap();
        let b = scratch_dir().unwrap();
        assert_ne!(a.path(), b.path(), "a new name each run");
        let mode = fs::metadata(a.path()).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700, "mode {mode:o}");
    }

    #[test]
    fn results_round_trip_and_truncation_is_refused() {
        let outcome = PeerOutcome {
            received: 7,
            latencies: vec![1, 20_000, 3],
        };
        let bytes = outcome.to_bytes();
        assert_eq!(PeerOutcome::from_bytes(&bytes).expect("parse"), outcome);
        assert!(PeerOutcome::from_bytes(&bytes[..bytes.len() - 8]).is_err());
        assert!(PeerOutcome::from_bytes(&bytes[..bytes.len() - 3]).is_err());
        assert!(PeerOutcome::from_bytes(b"AEOSERR1boom").is_err());
    }
}
