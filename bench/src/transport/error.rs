//! Why the benchmark or its peer failed.

use std::io;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::Duration;

use aeos_bus::BusError;

use super::Transport;

/// Why the benchmark (or its peer) failed; every variant names the transport and what failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("invalid transport benchmark configuration: {0}")]
    Config(String),
    #[error("{0}")]
    Setup(String),
    #[error("{transport}: {what}: {source}")]
    Bus {
        transport: Transport,
        what: &'static str,
        source: BusError,
    },
    #[error("{transport}: cannot {what} socket {path}: {source}")]
    Socket {
        transport: Transport,
        what: &'static str,
        path: PathBuf,
        source: io::Error,
    },
    #[error("{transport}: cannot start the peer process: {source}")]
    Spawn {
        transport: Transport,
        source: io::Error,
    },
    #[error("{transport}: cannot check on the peer process (pid {pid}): {source}")]
    PeerWait {
        transport: Transport,
        pid: u32,
        source: io::Error,
    },
    #[error("{transport}: the peer process (pid {pid}) exited with {status} before it {phase}{}",
        detail.as_deref().map(|d| format!(": {d}")).unwrap_or_default())]
    PeerExited {
        transport: Transport,
        pid: u32,
        status: ExitStatus,
        phase: &'static str,
        /// The peer's own error message, if it could write one.
        detail: Option<String>,
    },
    #[error("{transport}: the peer process (pid {pid}) did not {what} within {timeout:?}")]
    PeerTimeout {
        transport: Transport,
        pid: u32,
        what: &'static str,
        timeout: Duration,
    },
    #[error("{transport}: peer results {path}: {reason}")]
    Results {
        transport: Transport,
        path: PathBuf,
        reason: String,
    },
    #[error("{transport}: the peer received none of the {expected} messages")]
    NoMessages { transport: Transport, expected: u64 },
    #[error("{transport}: message seq {seq}: {reason}")]
    Payload {
        transport: Transport,
        seq: u64,
        reason: String,
    },
    #[error("{transport}: {what} timed out after {timeout:?}")]
    Timeout {
        transport: Transport,
        what: String,
        timeout: Duration,
    },
    #[error("transport peer arguments {args:?}: {reason}")]
    PeerArgs { args: Vec<String>, reason: String },
    #[error("{transport}: stopped by a signal")]
    Interrupted { transport: Transport },
}

pub(super) fn bus_error(
    transport: Transport,
    what: &'static str,
) -> impl FnOnce(BusError) -> BenchError {
    move |source| BenchError::Bus {
        transport,
        what,
        source,
    }
}

pub(super) fn socket_error<'a>(
    what: &'static str,
    path: &'a Path,
) -> impl FnOnce(io::Error) -> BenchError + 'a {
    move |source| BenchError::Socket {
        transport: Transport::Socket,
        what,
        path: path.to_path_buf(),
        source,
    }
}
