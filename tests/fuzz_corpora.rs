//! The fuzz corpora replayed as tests (CI's smoke of `fuzz/`; the long runs are
//! `scripts/fuzz`): every committed input of each target goes through the target's body
//! (`fuzz/bodies/`) and returns, including the inputs that once failed (`regress-*`).

#[path = "../fuzz/bodies/mod.rs"]
mod bodies;

use std::path::Path;

const CORPORA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fuzz/corpus");

/// Inputs on which a dependency panics when built with overflow checks (a debug build),
/// and which a release build, as shipped, reads to a clean error: skipped in debug builds.
/// mcap 0.26: a record longer than its chunk underflows `linear_reader.rs:745`.
const UPSTREAM_OVERFLOWS: [&str; 1] = ["regress-mcap-record-longer-than-chunk"];

fn replay(target: &str, run: fn(&[u8])) {
    let dir = Path::new(CORPORA).join(target);
    let mut inputs = 0;
    for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.expect("an entry").path();
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        if cfg!(debug_assertions) && UPSTREAM_OVERFLOWS.contains(&name.as_ref()) {
            eprintln!(
                "{target}: {name} skipped in a debug build (an overflow check in a dependency)"
            );
            continue;
        }
        run(&std::fs::read(&path).expect("an input"));
        inputs += 1;
    }
    assert!(inputs >= 1, "{}: empty corpus", dir.display());
    eprintln!("{target}: {inputs} inputs replayed");
}

#[test]
fn ros2_decode() {
    replay("ros2_decode", bodies::ros2_decode::run);
}

#[test]
fn flight_log() {
    replay("flight_log", bodies::flight_log::run);
}

#[test]
fn map_and_tum() {
    replay("map_and_tum", bodies::map_and_tum::run);
}

#[test]
fn ingest() {
    replay("ingest", bodies::ingest::run);
}

#[test]
fn config_sections() {
    replay("config_sections", bodies::config_sections::run);
}
