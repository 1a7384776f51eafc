//! The peer (subscriber) side, in the child process.

use super::peer_args::PeerArgs;
use super::results::{write_atomically, ERROR_MAGIC};
use super::{socket, zero_copy};
use super::{BenchError, Transport};

/// The subscriber side, in the child process. `args` are exactly what [`run_hop_bench`]
/// passed to `spawn_peer`. Writes its latencies (or its error) to the results file named in
/// them and returns when the last message has come.
pub fn run_hop_peer(args: &[String]) -> Result<(), BenchError> {
    let args = PeerArgs::parse(args)?;
    let outcome = match args.transport {
        Transport::ZeroCopy => zero_copy::receive(&args),
        Transport::Socket => socket::receive(&args),
    };
    let written = match &outcome {
        Ok(outcome) => write_atomically(&args.out, &outcome.to_bytes()),
        Err(e) => {
            let mut bytes = ERROR_MAGIC.to_vec();
            bytes.extend_from_slice(e.to_string().as_bytes());
            write_atomically(&args.out, &bytes)
        }
    };
    let outcome = outcome?;
    written.map_err(|e| BenchError::Results {
        transport: args.transport,
        path: args.out.clone(),
        reason: format!("cannot write: {e}"),
    })?;
    tracing::debug!(
        "{} ({} wake): peer received {} messages, measured {}",
        args.transport,
        args.wake,
        outcome.received,
        outcome.latencies.len()
    );
    Ok(())
}
