//! The arguments of one peer run: written by the parent ([`PeerArgs::to_args`]), parsed by
//! the peer ([`PeerArgs::parse`]).

use std::path::PathBuf;
use std::time::Duration;

use aeos_types::SCAN_MAX_POINTS;
use clap::builder::RangedU64ValueParser;
use clap::Parser;

use super::{BenchError, HopBenchConfig, Transport, WakeMode};
use super::{EXIT_TIMEOUT, HANDSHAKE_TIMEOUT};

/// `<zero-copy | socket> --messages N --points N --run-for-ms N --out FILE [options]`.
#[derive(Debug, Clone, PartialEq, Parser)]
#[command(
    name = "transport-peer",
    no_binary_name = true,
    disable_help_flag = true
)]
pub(super) struct PeerArgs {
    #[arg(value_enum)]
    pub(super) transport: Transport,
    #[arg(long, value_enum, default_value_t = WakeMode::Event)]
    pub(super) wake: WakeMode,
    #[arg(long)]
    pub(super) messages: u64,
    #[arg(long, default_value_t = 0)]
    pub(super) warmup: u64,
    #[arg(
        long,
        value_parser = RangedU64ValueParser::<usize>::new().range(1..=SCAN_MAX_POINTS as u64)
    )]
    pub(super) points: usize,
    /// The peer gives up after this long in all.
    #[arg(long = "run-for-ms", value_name = "MS", value_parser = parse_millis)]
    pub(super) run_for: Duration,
    #[arg(long)]
    pub(super) out: PathBuf,
    /// Zero-copy: the bus domain and iceoryx2 config file.
    #[arg(long, required_if_eq("transport", "zero-copy"))]
    pub(super) domain: Option<String>,
    #[arg(long = "iceoryx2-config")]
    pub(super) iceoryx2_config: Option<PathBuf>,
    /// Copy: the socket to connect to.
    #[arg(long, required_if_eq("transport", "socket"))]
    pub(super) socket: Option<PathBuf>,
}

fn parse_millis(arg: &str) -> Result<Duration, std::num::ParseIntError> {
    arg.parse().map(Duration::from_millis)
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

    /// Exactly what [`PeerArgs::to_args`] writes; an error naming what is wrong otherwise.
    pub(super) fn parse(args: &[String]) -> Result<Self, BenchError> {
        Self::try_parse_from(args).map_err(|e| {
            let message = e.to_string();
            let message = message.trim_end();
            BenchError::PeerArgs {
                args: args.to_vec(),
                reason: message
                    .strip_prefix("error: ")
                    .unwrap_or(message)
                    .to_string(),
            }
        })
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
        let valid = PeerArgs::new(
            Transport::ZeroCopy,
            WakeMode::Event,
            &HopBenchConfig::default(),
            "/tmp/z.lat".into(),
        );
        let err = PeerArgs::parse(&valid.to_args()).expect_err("refused");
        assert!(err.to_string().contains("--domain"), "{err}");
        let socket = PeerArgs {
            transport: Transport::Socket,
            ..valid.clone()
        };
        let err = PeerArgs::parse(&socket.to_args()).expect_err("refused");
        assert!(err.to_string().contains("--socket"), "{err}");
        let too_many_points = PeerArgs {
            points: SCAN_MAX_POINTS + 1,
            domain: Some("bench1_0".into()),
            ..valid
        };
        let err = PeerArgs::parse(&too_many_points.to_args()).expect_err("refused");
        assert!(err.to_string().contains("--points"), "{err}");
    }
}
