//! The subscriber side of the transport hop benchmark as a program of its own:
//! `aeos-bench-peer <args from run_hop_bench>`. The `aeos` CLI runs the same code as
//! `aeos bench transport-peer`; this binary lets tests and benches spawn it without the CLI.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match aeos_bench::transport::run_hop_peer(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("aeos-bench-peer: {e}");
            ExitCode::FAILURE
        }
    }
}
