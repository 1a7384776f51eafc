//! The parent's handle on the peer process.

use std::io;
use std::path::PathBuf;
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

use super::peer_args::PeerArgs;
use super::results::read_peer_error;
use super::{BenchError, Transport};

/// The peer process; killed and reaped on drop unless it has exited already.
pub(super) struct Peer {
    /// `None` once reaped.
    child: Option<Child>,
    /// How it exited, once reaped.
    status: Option<ExitStatus>,
    pid: u32,
    transport: Transport,
    results: PathBuf,
}

impl Peer {
    pub(super) fn spawn(
        spawn_peer: &dyn Fn(&[String]) -> io::Result<Child>,
        args: &PeerArgs,
    ) -> Result<Self, BenchError> {
        let child = spawn_peer(&args.to_args()).map_err(|source| BenchError::Spawn {
            transport: args.transport,
            source,
        })?;
        tracing::debug!("{}: peer process {} started", args.transport, child.id());
        Ok(Self {
            pid: child.id(),
            child: Some(child),
            status: None,
            transport: args.transport,
            results: args.out.clone(),
        })
    }

    /// An error if the peer has exited (whatever its status: it must not have yet).
    pub(super) fn check_alive(&mut self, phase: &'static str) -> Result<(), BenchError> {
        match self.try_wait()? {
            None => Ok(()),
            Some(status) => Err(self.exited(status, phase)),
        }
    }

    /// Like [`Peer::check_alive`], watching for `period`.
    pub(super) fn check_alive_for(
        &mut self,
        period: Duration,
        phase: &'static str,
    ) -> Result<(), BenchError> {
        let start = Instant::now();
        while start.elapsed() < period {
            self.check_alive(phase)?;
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }

    fn try_wait(&mut self) -> Result<Option<ExitStatus>, BenchError> {
        let Some(child) = self.child.as_mut() else {
            return Ok(self.status);
        };
        match child.try_wait() {
            Ok(Some(status)) => {
                self.child = None;
                self.status = Some(status);
                Ok(Some(status))
            }
            Ok(None) => Ok(None),
            Err(source) => Err(BenchError::PeerWait {
                transport: self.transport,
                pid: self.pid,
                source,
            }),
        }
    }

    fn exited(&self, status: ExitStatus, phase: &'static str) -> BenchError {
        BenchError::PeerExited {
            transport: self.transport,
            pid: self.pid,
            status,
            phase,
            detail: read_peer_error(&self.results),
        }
    }

    pub(super) fn timeout(&self, what: &'static str, timeout: Duration) -> BenchError {
        BenchError::PeerTimeout {
            transport: self.transport,
            pid: self.pid,
            what,
            timeout,
        }
    }

    /// Waits for the peer to exit successfully, calling `meanwhile` every few milliseconds.
    pub(super) fn wait_success(
        &mut self,
        timeout: Duration,
        mut meanwhile: impl FnMut() -> Result<(), BenchError>,
    ) -> Result<(), BenchError> {
        let start = Instant::now();
        loop {
            if let Some(status) = self.try_wait()? {
                return if status.success() {
                    Ok(())
                } else {
                    Err(self.exited(status, "reported its results"))
                };
            }
            if start.elapsed() > timeout {
                return Err(self.timeout("exit after the last message", timeout));
            }
            meanwhile()?;
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            if let Err(e) = child.kill() {
                tracing::warn!(
                    "{}: cannot kill peer process {}: {e}",
                    self.transport,
                    self.pid
                );
            }
            if let Err(e) = child.wait() {
                tracing::warn!(
                    "{}: cannot reap peer process {}: {e}",
                    self.transport,
                    self.pid
                );
            }
        }
    }
}
