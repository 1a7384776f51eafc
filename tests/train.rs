//! `aeos train` end to end on a smoke-size run: it writes its curve, weights and
//! checkpoint, and a run stopped and resumed ends bit for bit where an uninterrupted one
//! does.

use std::path::Path;
use std::process::Command;

/// The smoke run's settings: three updates of 15 steps on the road tunnel.
const RUN: [&str; 13] = [
    "train",
    "--scenes",
    "road-tunnel",
    "--envs",
    "1",
    "--steps",
    "45",
    "--steps-per-update",
    "15",
    "--episode-s",
    "4",
    "--checkpoint-every",
    "1",
];

fn train(out: &Path, extra: &[&str]) {
    let status = Command::new(env!("CARGO_BIN_EXE_aeos"))
        .args(RUN)
        .arg("--out")
        .arg(out)
        .args(extra)
        .env("RUST_LOG", "warn")
        .status()
        .expect("aeos train runs");
    assert!(status.success(), "aeos train {extra:?}: {status}");
}

/// train.csv without its timing columns (wall_s, steps_per_s).
fn rows(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("train.csv"))
        .expect("train.csv")
        .lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != 2 && *i != 3)
                .map(|(_, c)| c)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

#[test]
fn a_stopped_and_resumed_run_ends_where_an_uninterrupted_one_does() {
    let root = tempfile::tempdir().expect("tempdir");
    let straight = root.path().join("straight");
    train(&straight, &[]);
    for file in [
        "policy.ncm",
        "policy.json",
        "checkpoint.bin",
        "learning_curve.png",
    ] {
        assert!(straight.join(file).is_file(), "{file} written");
    }
    let straight_rows = rows(&straight);
    assert_eq!(straight_rows.len(), 4, "a header and three updates");

    let split = root.path().join("split");
    train(&split, &["--max-updates", "1"]);
    assert_eq!(rows(&split).len(), 2, "stopped after one update");
    // The run's settings come from its args.json: --resume alone goes on.
    let status = Command::new(env!("CARGO_BIN_EXE_aeos"))
        .args(["train", "--checkpoint-every", "1", "--resume"])
        .arg(&split)
        .env("RUST_LOG", "warn")
        .status()
        .expect("aeos train --resume runs");
    assert!(status.success());
    assert_eq!(rows(&split), straight_rows, "the same updates");
    assert_eq!(
        std::fs::read(split.join("policy.ncm")).expect("weights"),
        std::fs::read(straight.join("policy.ncm")).expect("weights"),
        "the same weights, bit for bit"
    );

    // A checkpoint of other settings than the run's is refused, and so is a corrupt one,
    // by name.
    let kept = split.join("args.json");
    let settings = std::fs::read_to_string(&kept).expect("args.json");
    std::fs::write(&kept, settings.replace("road-tunnel", "building")).expect("write");
    let other = Command::new(env!("CARGO_BIN_EXE_aeos"))
        .args(["train", "--resume"])
        .arg(&split)
        .output()
        .expect("aeos train runs");
    assert!(!other.status.success());
    assert!(String::from_utf8_lossy(&other.stderr).contains("another run's settings"));
    std::fs::write(&kept, settings).expect("write back");
    let checkpoint = split.join("checkpoint.bin");
    let bytes = std::fs::read(&checkpoint).expect("checkpoint");
    std::fs::write(&checkpoint, &bytes[..bytes.len() / 2]).expect("truncate");
    let corrupt = Command::new(env!("CARGO_BIN_EXE_aeos"))
        .args(["train", "--scenes", "road-tunnel", "--resume"])
        .arg(&split)
        .output()
        .expect("aeos train runs");
    assert!(!corrupt.status.success());
    let stderr = String::from_utf8_lossy(&corrupt.stderr);
    assert!(stderr.contains("checkpoint.bin"), "{stderr}");
    // The checkpoint before the damaged one was kept, and the error points to it.
    assert!(
        stderr.contains("checkpoint.previous.bin (update 2), is intact"),
        "{stderr}"
    );
    std::fs::rename(split.join("checkpoint.previous.bin"), &checkpoint).expect("move back");
    let again = Command::new(env!("CARGO_BIN_EXE_aeos"))
        .args(RUN)
        .args(["--resume"])
        .arg(&split)
        .args(["--max-updates", "0"])
        .env("RUST_LOG", "warn")
        .status()
        .expect("aeos train --resume runs");
    assert!(again.success(), "the earlier checkpoint resumes");
}
