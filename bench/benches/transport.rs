//! `cargo bench -p aeos-bench --bench transport`: the transport hop benchmark with default
//! settings (2,000 messages after 100 warm-up, 2 ms apart, 24,000 points), printed as a
//! Markdown table. Runs without the `aeos` CLI: it spawns itself as the peer.
//!
//! Optional settings: `--messages N`, `--warmup N`, `--period-us N`, `--points N`,
//! `--wake event|poll|both` (default both), `--json`.

use std::process::{Command, ExitCode};
use std::time::Duration;

use aeos_bench::transport::{run_hop_bench, run_hop_peer, HopBenchConfig, WakeMode};

/// First argument of the re-executed benchmark when it is the peer.
const PEER: &str = "__aeos_transport_peer";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some(PEER) {
        return match run_hop_peer(&args[1..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("transport peer: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let mut config = HopBenchConfig::default();
    let mut json = false;
    let mut rest = args.iter();
    while let Some(arg) = rest.next() {
        let mut number = |name: &str| -> Option<u64> {
            let value = rest.next()?;
            match value.parse() {
                Ok(v) => Some(v),
                Err(e) => {
                    eprintln!("{name} {value:?}: {e}");
                    None
                }
            }
        };
        let ok = match arg.as_str() {
            "--messages" => number(arg).map(|v| config.messages = v as usize),
            "--warmup" => number(arg).map(|v| config.warmup = v as usize),
            "--period-us" => number(arg).map(|v| config.period = Duration::from_micros(v)),
            "--points" => number(arg).map(|v| config.points = v as usize),
            "--wake" => match rest.next().map(|v| WakeMode::parse_selection(v)) {
                Some(Ok(wake)) => {
                    config.wake = wake;
                    Some(())
                }
                Some(Err(e)) => {
                    eprintln!("{e}");
                    None
                }
                None => {
                    eprintln!("--wake needs event | poll | both");
                    None
                }
            },
            "--json" => {
                json = true;
                Some(())
            }
            // What cargo passes to every benchmark (`--bench`, filters): ignored.
            _ => Some(()),
        };
        if ok.is_none() {
            return ExitCode::FAILURE;
        }
    }
    let exe = match std::env::current_exe() {
        Ok(exe) => exe,
        Err(e) => {
            eprintln!("cannot find this benchmark's own executable: {e}");
            return ExitCode::FAILURE;
        }
    };
    let spawn = |peer_args: &[String]| Command::new(&exe).arg(PEER).args(peer_args).spawn();
    match run_hop_bench(&config, &spawn) {
        Ok(report) => {
            println!("{}", report.to_markdown());
            if json {
                match serde_json::to_string_pretty(&report) {
                    Ok(text) => println!("{text}"),
                    Err(e) => eprintln!("cannot write the report as JSON: {e}"),
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("transport hop benchmark failed: {e}");
            ExitCode::FAILURE
        }
    }
}
