//! `aeos bench latency --scenes all [--runs 3]` (and `aeos bench stress --scenes ...`): a
//! flight of each scene, recorded once and reused, replayed into the stages in turn, and
//! one table of every scene: per stage and end to end, the median over the rounds of p50,
//! p99 and max, the spread of the p99, drops and late commands, headed by the machine.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use serde::Serialize;

use crate::commands::bench_latency::{measure, LatencyArgs, LatencyReport, ORDER};
use crate::commands::latency_stats::END_TO_END;
use crate::commands::sim::{record, FlightArgs, RecordArgs};
use crate::commands::stress::StressArgs;

/// The stages and end to end: [`ORDER`] without the serial link.
const COLUMNS: &[&str] = ORDER.split_at(6).0;

/// The machine a table was measured on, so that runs on other CPUs can be compared.
#[derive(Debug, Serialize)]
pub struct Machine {
    pub cpu: String,
    pub cores: usize,
    pub avx2: bool,
    pub avx512: bool,
    pub kernel: String,
    pub commit: String,
    pub date_utc: String,
}

impl Machine {
    pub fn here() -> Self {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let field = |name: &str| {
            cpuinfo
                .lines()
                .find(|l| l.starts_with(name))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        };
        let flags = field("flags").unwrap_or_default();
        let has = |flag: &str| flags.split_whitespace().any(|f| f == flag);
        let dirty = env!("AEOS_SOURCE_DIRTY") == "1";
        let commit = env!("AEOS_SOURCE_COMMIT");
        Self {
            cpu: field("model name").unwrap_or_else(|| "unknown CPU".into()),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            avx2: has("avx2"),
            avx512: has("avx512f"),
            kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
                .map_or_else(|_| "unknown".into(), |k| k.trim().to_string()),
            commit: format!(
                "{}{}",
                commit.get(..12).unwrap_or(commit),
                if dirty { " (with changes)" } else { "" }
            ),
            date_utc: chrono::Utc::now().format("%Y-%m-%d %H:%M UTC").to_string(),
        }
    }

    pub fn describe(&self) -> String {
        format!(
            "{}, {} cores, AVX2 {}, AVX-512 {}; Linux {}; aeos {}; {}",
            self.cpu,
            self.cores,
            if self.avx2 { "yes" } else { "no" },
            if self.avx512 { "yes" } else { "no" },
            self.kernel,
            self.commit,
            self.date_utc
        )
    }
}

/// One scene over the rounds.
#[derive(Debug, Serialize)]
struct SceneRow {
    scene: String,
    flight: PathBuf,
    rounds: usize,
    /// Per column: the median over the rounds of each percentile, us.
    median_us: BTreeMap<String, Quantiles>,
    /// The end-to-end p99 of every round, us.
    end_to_end_p99_us: Vec<u64>,
    dropped: u64,
    late: u64,
    bus_drops: u64,
}

#[derive(Debug, Serialize)]
struct Quantiles {
    p50: u64,
    p99: u64,
    max: u64,
}

#[derive(Debug, Serialize)]
struct ScenesReport {
    machine: Machine,
    speed: String,
    stress: Option<String>,
    scenes: Vec<SceneRow>,
}

fn median(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    match v.len() {
        0 => 0,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2,
    }
}

/// The scene's flight in `dir`, recorded when it is not there yet (written under a
/// temporary name first, so that an interrupted recording is never reused).
fn flight_of(scene: &str, dir: &Path, seconds: f64) -> anyhow::Result<PathBuf> {
    let path = dir.join(format!("{scene}-{seconds}s-fixed-fast-seed1.mcap"));
    if path.exists() {
        return Ok(path);
    }
    let partial = dir.join(format!(".{scene}-{seconds}s.partial.mcap"));
    let _ = std::fs::remove_file(&partial);
    record(RecordArgs {
        flight: FlightArgs {
            scene: Some(scene.to_string()),
            map: None,
            trajectory: None,
            motion: None,
            human_like: false,
            sensor: None,
            seed: 1,
        },
        policy: "fixed-fast".into(),
        duration: Some(seconds),
        out: partial.clone(),
        parallel: true,
    })?;
    std::fs::rename(&partial, &path)
        .with_context(|| format!("cannot move {} to {}", partial.display(), path.display()))?;
    Ok(path)
}

pub fn run(args: &LatencyArgs, stress: Option<&StressArgs>) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(args.runs >= 1, "--runs must be at least 1");
    anyhow::ensure!(
        args.seconds > 0.0 && args.seconds.is_finite(),
        "--seconds must be positive, got {}",
        args.seconds
    );
    anyhow::ensure!(
        args.transport == crate::commands::bench_latency::TransportChoice::ZeroCopy,
        "--scenes measures the zero-copy transport; compare transports on one flight"
    );
    let every = args.scenes.iter().any(|s| s == "all");
    let kinds = crate::commands::sim::scene_kinds(if every { &[] } else { &args.scenes })?;
    crate::out_dir::prepare(&args.report, "--report")?;
    std::fs::create_dir_all(&args.flights)
        .with_context(|| format!("cannot create {}", args.flights.display()))?;
    let machine = Machine::here();
    println!("{}", machine.describe());
    let mut flights = Vec::new();
    for kind in &kinds {
        flights.push((
            kind.name(),
            flight_of(kind.name(), &args.flights, args.seconds)?,
        ));
    }
    // Round by round, so that a slow spell of the machine falls on every scene.
    let mut reports: BTreeMap<&str, Vec<LatencyReport>> = BTreeMap::new();
    for round in 1..=args.runs {
        for (scene, flight) in &flights {
            tracing::info!("round {round}/{}: {scene}", args.runs);
            let dir = args.report.join(scene).join(format!("round-{round}"));
            let mut measured = measure(args, flight, &dir, stress)?;
            reports.entry(scene).or_default().append(&mut measured);
        }
    }
    let scenes: Vec<SceneRow> = flights
        .iter()
        .map(|(scene, flight)| {
            let runs = reports.remove(scene).unwrap_or_default();
            let median_us = COLUMNS
                .iter()
                .map(|&column| {
                    let pick = |f: fn(&crate::commands::latency_stats::LatencyUs) -> u64| {
                        median(
                            runs.iter()
                                .filter_map(|r| r.latency_us.get(column).map(f))
                                .collect(),
                        )
                    };
                    let q = Quantiles {
                        p50: pick(|l| l.p50),
                        p99: pick(|l| l.p99),
                        max: pick(|l| l.max),
                    };
                    (column.to_string(), q)
                })
                .collect();
            SceneRow {
                scene: scene.to_string(),
                flight: flight.clone(),
                rounds: runs.len(),
                median_us,
                end_to_end_p99_us: runs
                    .iter()
                    .filter_map(|r| r.latency_us.get(END_TO_END).map(|l| l.p99))
                    .collect(),
                dropped: runs.iter().map(|r| r.dropped_scans).sum(),
                late: runs.iter().map(|r| r.late_commands).sum(),
                bus_drops: runs.iter().map(|r| r.bus_drops).sum(),
            }
        })
        .collect();
    let report = ScenesReport {
        machine,
        speed: if args.max {
            "max".into()
        } else {
            format!("{}x", args.speed)
        },
        stress: stress.map(|s| {
            let cpus: Vec<String> = s.cpus.iter().map(|c| c.to_string()).collect();
            format!(
                "--cpus {} --load {}{}",
                cpus.join(","),
                s.load,
                if s.rt { " --rt" } else { "" }
            )
        }),
        scenes,
    };
    let markdown = to_markdown(&report, args.seconds);
    std::fs::write(args.report.join("scenes.md"), &markdown)?;
    std::fs::write(
        args.report.join("scenes.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    println!("{markdown}");
    println!(
        "wrote {}/{{scenes.md, scenes.json}} and every run's report in <scene>/round-<n>/",
        args.report.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn to_markdown(r: &ScenesReport, seconds: f64) -> String {
    let ms = |us: u64| format!("{:.2}", us as f64 / 1000.0);
    let rounds = r.scenes.first().map_or(0, |s| s.rounds);
    let mut s = format!(
        "Machine: {}\n\nEach scene's {seconds} s fixed-fast flight (noise seed 1) replayed at {} into the stages{}, {rounds} round(s) over the scenes; \
         the median over the rounds of each percentile, ms; end-to-end p99 of every round beside it.\n\n",
        r.machine.describe(),
        r.speed,
        r.stress
            .as_deref()
            .map_or(String::new(), |s| format!(" under stress ({s})")),
    );
    s.push_str("| scene |");
    for c in COLUMNS {
        s.push_str(&format!(" {c} p50 / p99 |"));
    }
    s.push_str(" scan->command max | p99 of each round | dropped | late | bus drops |\n|---|");
    s.push_str(&"---:|".repeat(COLUMNS.len() + 5));
    s.push('\n');
    for row in &r.scenes {
        s.push_str(&format!("| {} |", row.scene));
        for c in COLUMNS {
            match row.median_us.get(*c) {
                Some(q) => s.push_str(&format!(" {} / {} |", ms(q.p50), ms(q.p99))),
                None => s.push_str(" - |"),
            }
        }
        let max = row.median_us.get(END_TO_END).map_or(0, |q| q.max);
        let each: Vec<String> = row.end_to_end_p99_us.iter().map(|&u| ms(u)).collect();
        s.push_str(&format!(
            " {} | {} | {} | {} | {} |\n",
            ms(max),
            each.join(", "),
            row.dropped,
            row.late,
            row.bus_drops
        ));
    }
    s
}
