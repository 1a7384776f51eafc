//! `aeos train` end to end on a smoke-size run: it writes its curve, weights and
//! checkpoint, and a run stopped and resumed ends bit for bit where an uninterrupted one
//! does.

use std::path::Path;
use std::process::Command;

/// The smoke run's settings: three updates of 15 steps on the road tunnel, judged on 4 s
/// of its held-out part before the first update, after the second and at the end.
const RUN: [&str; 17] = [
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
    "--heldout-every",
    "2",
    "--heldout-s",
    "4",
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
    let judged = std::fs::read_to_string(straight.join("heldout.csv")).expect("heldout.csv");
    let updates: Vec<&str> = judged
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .collect();
    assert_eq!(
        updates,
        ["0", "2", "3"],
        "judged at 0, every 2 and at the end:\n{judged}"
    );
    for line in judged.lines().skip(1) {
        let ape: f64 = line
            .split(',')
            .nth(3)
            .expect("ape_m")
            .parse()
            .expect("a number");
        assert!(ape.is_finite() && ape > 0.0 && ape < 1.0, "{line}");
    }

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
        std::fs::read_to_string(split.join("heldout.csv")).expect("heldout.csv"),
        judged,
        "the same judgements"
    );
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

#[test]
fn reference_policies_are_flown_over_the_same_windows_and_compared() {
    let root = tempfile::tempdir().expect("tempdir");
    let out = root.path().join("probe");
    let status = Command::new(env!("CARGO_BIN_EXE_aeos"))
        .args([
            "train",
            "--scenes",
            "road-tunnel",
            "--episode-s",
            "4",
            "--reward-of",
            "fixed-slow,fixed-fast",
            "--episodes",
            "2",
            "--out",
        ])
        .arg(&out)
        .env("RUST_LOG", "warn")
        .status()
        .expect("aeos train --reward-of runs");
    assert!(status.success());
    let table = std::fs::read_to_string(out.join("reward-of.md")).expect("reward-of.md");
    assert!(table.contains("| road-tunnel | fixed-slow |"), "{table}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("reward-of.json")).expect("json"))
            .expect("valid JSON");
    let speed = |k: usize| -> f64 {
        let episodes = json[k]["episodes"].as_array().expect("episodes");
        assert_eq!(episodes.len(), 2);
        episodes
            .iter()
            .map(|e| e["mean_abs_action"].as_f64().expect("speed"))
            .sum::<f64>()
            / 2.0
    };
    assert_eq!(json[0]["policy"], "fixed-slow");
    assert!(
        speed(0) < 2.5 && speed(1) > 7.0,
        "each flew its own speed: {} and {} rad/s",
        speed(0),
        speed(1)
    );
    assert!(!out.join("checkpoint.bin").exists(), "nothing trained");

    let unknown = Command::new(env!("CARGO_BIN_EXE_aeos"))
        .args([
            "train",
            "--scenes",
            "road-tunnel",
            "--reward-of",
            "fast",
            "--out",
        ])
        .arg(root.path().join("unknown"))
        .output()
        .expect("aeos train runs");
    assert!(!unknown.status.success());
    let stderr = String::from_utf8_lossy(&unknown.stderr);
    assert!(stderr.contains("--reward-of \"fast\""), "{stderr}");
}

#[test]
fn correlated_exploration_is_a_run_of_its_own_and_bad_times_are_refused() {
    let root = tempfile::tempdir().expect("tempdir");
    let bad = Command::new(env!("CARGO_BIN_EXE_aeos"))
        .args(RUN)
        .args(["--exploration-correlation-s", "-1", "--out"])
        .arg(root.path().join("bad"))
        .output()
        .expect("aeos train runs");
    assert!(!bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        stderr.contains("--exploration-correlation-s") && stderr.contains("-1"),
        "{stderr}"
    );

    let (white, correlated) = (root.path().join("white"), root.path().join("correlated"));
    train(&white, &[]);
    train(&correlated, &["--exploration-correlation-s", "1"]);
    let (w, c) = (rows(&white), rows(&correlated));
    assert_eq!(w[0], c[0], "the same columns");
    assert_ne!(w[1..], c[1..], "the correlated noise changed nothing");
    let settings = std::fs::read_to_string(correlated.join("args.json")).expect("args.json");
    assert!(
        settings.contains("\"exploration_correlation_s\": 1.0"),
        "{settings}"
    );
    let description = std::fs::read_to_string(correlated.join("run.txt")).expect("run.txt");
    assert!(
        description.contains("exploration noise correlated over 1 s"),
        "{description}"
    );
}
