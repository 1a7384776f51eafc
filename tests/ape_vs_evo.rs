//! `aeos ape` agrees with evo's `evo_ape` on real TUM RGB-D trajectories, and names the file
//! (and line) of bad input.
//!
//! Uses `../shared/data/trajectories` (skipped with a message when absent) and, for the
//! comparison of every statistic, `AEOS_PYTHON`: a Python with
//! `scripts/requirements-check.txt` installed (evo), as `scripts/test` sets up. Without it
//! that test says so and passes, except under CI, where it fails.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const AEOS: &str = env!("CARGO_BIN_EXE_aeos");
const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/trajectories");
const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_ape_evo.py");

/// (name, reference, estimate)
const PAIRS: [(&str, &str, &str); 2] = [
    (
        "fr1_xyz",
        "freiburg1_xyz-groundtruth.txt",
        "freiburg1_xyz-rgbdslam.txt",
    ),
    ("fr2_desk", "fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt"),
];
const STATS: [&str; 7] = ["rmse", "mean", "median", "std", "min", "max", "sse"];

fn data_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(DATA);
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIPPED: {DATA} is absent (the shared real-data directory)");
        None
    }
}

fn aeos_ape(args: &[&str]) -> Output {
    Command::new(AEOS)
        .arg("ape")
        .args(args)
        .env("RUST_LOG", "off")
        .output()
        .expect("run aeos ape")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The value printed on the `name` line of `aeos ape`'s report.
fn printed<'a>(stdout: &'a str, name: &str) -> &'a str {
    stdout
        .lines()
        .find_map(|l| {
            let mut words = l.split_whitespace();
            (words.next() == Some(name)).then(|| words.next()).flatten()
        })
        .unwrap_or_else(|| panic!("no {name} line in:\n{stdout}"))
}

#[test]
fn se3_rmse_is_evos_on_fr1_xyz_and_fr2_desk() {
    let Some(data) = data_dir() else { return };
    // evo 1.38.1, `evo_ape tum REF EST -a` (FACTS.md).
    for ((name, reference, estimate), evo_rmse) in PAIRS.iter().zip(["0.013470", "0.008119"]) {
        let out = aeos_ape(&[
            "--ref",
            data.join(reference).to_str().unwrap(),
            "--est",
            data.join(estimate).to_str().unwrap(),
            "--align",
            "se3",
        ]);
        let stdout = text(&out.stdout);
        assert!(
            out.status.success(),
            "{name}: {stdout}\n{}",
            text(&out.stderr)
        );
        assert_eq!(printed(&stdout, "alignment"), "se3", "{stdout}");
        assert_eq!(printed(&stdout, "rmse"), evo_rmse, "{name}:\n{stdout}");
    }
}

#[test]
fn every_statistic_is_evos_for_se3_sim3_and_no_alignment() {
    let Some(python) = std::env::var_os("AEOS_PYTHON") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set AEOS_PYTHON (see scripts/test)"
        );
        eprintln!("SKIPPED: AEOS_PYTHON is not set; run scripts/test to compare with evo");
        return;
    };
    let Some(data) = data_dir() else { return };
    let output = Command::new(python)
        .arg(SCRIPT)
        .arg(&data)
        .env("MPLBACKEND", "Agg")
        .output()
        .expect("run python");
    assert!(
        output.status.success(),
        "check_ape_evo.py failed:\n{}\n{}",
        text(&output.stdout),
        text(&output.stderr)
    );
    let evo: serde_json::Value = serde_json::from_slice(&output.stdout).expect("evo's JSON");
    let cases = evo["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), PAIRS.len() * 3, "{evo}");

    let dir = tempfile::tempdir().expect("temp dir");
    for case in cases {
        let (pair, align) = (
            case["pair"].as_str().unwrap(),
            case["align"].as_str().unwrap(),
        );
        let json = dir.path().join(format!("{pair}_{align}.json"));
        let out = aeos_ape(&[
            "--ref",
            case["ref"].as_str().unwrap(),
            "--est",
            case["est"].as_str().unwrap(),
            "--align",
            align,
            "--t-max-diff",
            "0.01",
            "--json",
            json.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{pair} {align}: {}\n{}",
            text(&out.stdout),
            text(&out.stderr)
        );
        let ours: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).expect("read --json"))
                .expect("our JSON");
        assert_eq!(ours["alignment"], align, "{ours}");
        assert_eq!(ours["pairs"], case["pairs"], "{pair} {align}: pose pairs");
        for stat in STATS {
            let (a, e) = (
                ours[stat].as_f64().expect(stat),
                case["stats"][stat].as_f64().expect(stat),
            );
            assert!(
                (a - e).abs() <= 1e-6,
                "{pair} {align} {stat}: aeos {a} vs evo {} {e}",
                evo["evo"]
            );
            eprintln!("{pair:8} {align:4} {stat:6} aeos {a:.9} evo {e:.9}");
        }
    }
}

fn write(dir: &Path, name: &str, content: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, content).expect("write");
    path
}

fn fails_naming(args: &[&str], expected: &[&str]) {
    let out = aeos_ape(args);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
    for e in expected {
        assert!(stderr.contains(e), "{args:?}: expected {e:?} in:\n{stderr}");
    }
}

#[test]
fn bad_input_names_the_file_and_line() {
    let dir = tempfile::tempdir().expect("temp dir");
    let good = write(
        dir.path(),
        "good.tum",
        "# t x y z qx qy qz qw\n\
         1.0 0 0 0 0 0 0 1\n\
         2.0 1 0 0 0 0 0 1\n\
         3.0 1 1 0 0 0 0 1\n\
         4.0 0 1 1 0 0 0 1\n",
    );
    let bad = write(
        dir.path(),
        "bad.tum",
        "# t x y z qx qy qz qw\n\
         1.0 0 0 0 0 0 0 1\n\
         2.0 1 0 zero 0 0 0 1\n",
    );
    let later = write(
        dir.path(),
        "later.tum",
        "11.0 0 0 0 0 0 0 1\n12.0 1 0 0 0 0 0 1\n13.0 1 1 0 0 0 0 1\n",
    );
    let line = write(
        dir.path(),
        "line.tum",
        "1.0 0 0 0 0 0 0 1\n2.0 1 1 1 0 0 0 1\n3.0 2 2 2 0 0 0 1\n4.0 3 3 3 0 0 0 1\n",
    );
    let few = write(
        dir.path(),
        "few.tum",
        "1.0 0 0 0 0 0 0 1\n2.0 1 0 0 0 0 0 1\n",
    );
    let (good, bad, later, line, few) = (
        good.to_str().unwrap(),
        bad.to_str().unwrap(),
        later.to_str().unwrap(),
        line.to_str().unwrap(),
        few.to_str().unwrap(),
    );
    let missing = dir.path().join("missing.tum");
    let missing = missing.to_str().unwrap();

    fails_naming(&["--ref", missing, "--est", good], &[missing]);
    fails_naming(&["--ref", good, "--est", missing], &[missing]);
    fails_naming(
        &["--ref", good, "--est", bad],
        &[&format!("{bad}:3:"), "field z"],
    );
    fails_naming(
        &["--ref", good, "--est", later],
        &[&format!(
            "no pose pairs within 0.01 s: {good} spans 1.000000..4.000000 s, \
             {later} spans 11.000000..13.000000 s"
        )],
    );
    fails_naming(
        &["--ref", good, "--est", few, "--align", "se3"],
        &[good, few, "2 pose pairs, but an alignment needs at least 3"],
    );
    fails_naming(
        &["--ref", line, "--est", line, "--align", "se3"],
        &[line, "degenerate alignment", "collinear"],
    );

    // The offset brings `later` onto `good`: three pairs, enough for SE(3).
    let out = aeos_ape(&[
        "--ref",
        good,
        "--est",
        later,
        "--t-offset",
        "-10",
        "--align",
        "se3",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(printed(&text(&out.stdout), "pairs"), "3");
}
