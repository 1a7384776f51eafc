//! The arguments of one peer run: written by the parent ([`PeerArgs::to_args`]), parsed by
//! the peer ([`PeerArgs::parse`]).

use std::path::PathBuf;
use std::time::Duration;

use aeos_types::SCAN_MAX_POINTS;

use super::{BenchError, HopBenchConfig, Transport, WakeMode};
use super::{EXIT_TIMEOUT, HANDSHAKE_TIMEOUT};

/// The arguments of one peer run.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PeerArgs {
    pub(super) transport: Transport,
    pub(super) wake: WakeMode,
    pub(super) messages: u64,
    pub(super) warmup: u64,
    pub(super) points: usize,
    /// The peer gives up after this long in all.
    pub(super) run_for: Duration,
    pub(super) out: PathBuf,
    /// Zero-copy: the bus domain and iceoryx2 config file.
    pub(super) domain: Option<String>,
    pub(super) iceoryx2_config: Option<PathBuf>,
    /// Copy: the socket to connect to.
    pub(super) socket: Option<PathBuf>,
}

impl PeerArgs {
    pub(super) fn new(
        transport: Transport,
        wake: WakeMode,
        config: &HopBenchConfig,
        out: PathBuf,
    ) -> Self {
        let total = (config.messages + config.warmup) as u32;
        let run_for = HANDSHAKE_TIMEOUT + config.period * total + EXIT_TIMEOUT;
        Self {
            transport,
            wake,
            messages: config.messages as u64,
            warmup: config.warmup as u64,
            points: config.points,
            run_for,
            out,
            domain: None,
            iceoryx2_config: None,
            socket: None,
        }
    }

    pub(super) fn total(&self) -> u64 {
        self.messages + self.warmup
    }

    pub(super) fn to_args(&self) -> Vec<String> {
        let mut args = vec![
            self.transport.arg().to_string(),
            "--wake".into(),
            self.wake.arg().to_string(),
            "--messages".into(),
            self.messages.to_string(),
            "--warmup".into(),
            self.warmup.to_string(),
            "--points".into(),
            self.points.to_string(),
            "--run-for-ms".into(),
            self.run_for.as_millis().to_string(),
            "--out".into(),
            self.out.display().to_string(),
        ];
        if let Some(domain) = &self.domain {
            args.extend(["--domain".into(), domain.clone()]);
        }
        if let Some(path) = &self.iceoryx2_config {
            args.extend(["--iceoryx2-config".into(), path.display().to_string()]);
        }
        if let Some(path) = &self.socket {
            args.extend(["--socket".into(), path.display().to_string()]);
        }
        args
    }

    pub(super) fn parse(args: &[String]) -> Result<Self, BenchError> {
        let bad = |reason: String| BenchError::PeerArgs {
            args: args.to_vec(),
            reason,
        };
        let (first, rest) = args
            .split_first()
            .ok_or_else(|| bad("expected the transport (zero-copy | socket) first".into()))?;
        let transport = Transport::from_arg(first).ok_or_else(|| {
            bad(format!(
                "unknown transport {first:?} (expected zero-copy | socket)"
            ))
        })?;
        if rest.len() % 2 != 0 {
            return Err(bad("options must come as --name value pairs".into()));
        }
        let mut wake = WakeMode::Event;
        let mut messages = None;
        let mut warmup = None;
        let mut points = None;
        let mut run_for = None;
        let mut out = None;
        let mut domain = None;
        let mut iceoryx2_config = None;
        let mut socket = None;
        for pair in rest.chunks(2) {
            let (name, value) = (pair[0].as_str(), pair[1].as_str());
            let number = || {
                value
                    .parse::<u64>()
                    .map_err(|e| bad(format!("{name} {value:?}: {e}")))
            };
            match name {
                "--wake" => {
                    wake = WakeMode::ALL
                        .into_iter()
                        .find(|w| w.arg() == value)
                        .ok_or_else(|| bad(format!("--wake {value:?}: expected event | poll")))?
                }
                "--messages" => messages = Some(number()?),
                "--warmup" => warmup = Some(number()?),
                "--points" => points = Some(number()? as usize),
                "--run-for-ms" => run_for = Some(Duration::from_millis(number()?)),
                "--out" => out = Some(PathBuf::from(value)),
                "--domain" => domain = Some(value.to_string()),
                "--iceoryx2-config" => iceoryx2_config = Some(PathBuf::from(value)),
                "--socket" => socket = Some(PathBuf::from(value)),
                other => return Err(bad(format!("unknown option {other:?}"))),
            }
        }
        let parsed = Self {
            transport,
            wake,
            messages: messages.ok_or_else(|| bad("--messages is missing".into()))?,
            warmup: warmup.unwrap_or(0),
            points: points.ok_or_else(|| bad("--points is missing".into()))?,
            run_for: run_for.ok_or_else(|| bad("--run-for-ms is missing".into()))?,
            out: out.ok_or_else(|| bad("--out is missing".into()))?,
            domain,
            iceoryx2_config,
            socket,
        };
        if parsed.points == 0 || parsed.points > SCAN_MAX_POINTS {
            return Err(bad(format!("--points must be 1..={SCAN_MAX_POINTS}")));
        }
        match transport {
            Transport::ZeroCopy if parsed.domain.is_none() => {
                Err(bad("--domain is missing".into()))
            }
            Transport::Socket if parsed.socket.is_none() => Err(bad("--socket is missing".into())),
            _ => Ok(parsed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peer_args_round_trip() {
        let config = HopBenchConfig::default();
        let mut args = PeerArgs::new(
            Transport::ZeroCopy,
            WakeMode::Event,
            &config,
            "/tmp/x.lat".into(),
        );
        args.domain = Some("bench1_0".into());
        args.iceoryx2_config = Some("/etc/iceoryx2.toml".into());
        assert_eq!(PeerArgs::parse(&args.to_args()).expect("parse"), args);
        let mut args = PeerArgs::new(
            Transport::Socket,
            WakeMode::Poll,
            &config,
            "/tmp/y.lat".into(),
        );
        args.socket = Some("/tmp/s.sock".into());
        assert_eq!(PeerArgs::parse(&args.to_args()).expect("parse"), args);
    }

    #[test]
    fn bad_peer_args_are_named() {
        let err = PeerArgs::parse(&["carrier-pigeon".into()]).expect_err("refused");
        assert!(err.to_string().contains("carrier-pigeon"), "{err}");
        let args: Vec<String> = ["socket", "--messages", "3", "--points", "10"]
            .map(String::from)
            .to_vec();
        let err = PeerArgs::parse(&args).expect_err("refused");
        assert!(err.to_string().contains("--run-for-ms"), "{err}");
    }
}
