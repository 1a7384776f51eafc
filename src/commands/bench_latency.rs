//! `aeos bench latency FLIGHT.mcap`: the onboard stages under the supervisor, the flight
//! replayed into them on its recorded schedule, and every stage's latency from the motor
//! commands' traces.

use std::path::{Path, PathBuf};
use std::time::Instant;

use aeos_bus::BusConfig;
use aeos_replay::{FlightLog, MessageBuf};
use aeos_types::{MessageKind, MotorCommand, Odometry};
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::commands::fly::processes::{service_entry, STAGES};
use crate::commands::latency_stats::{LatencyUs, StageLatencies, END_TO_END};
use crate::commands::stress::{Stress, StressApplied, StressArgs};
use crate::onboard_config::OnboardConfig;
use crate::plots::canvas::{colormap, Canvas};
use crate::supervisor::{run_with, Progress, StatusTable};

#[derive(Debug, Args)]
pub struct LatencyArgs {
    /// A sensor log: sensor/lidar, sensor/imu, sensor/encoder (e.g. from `aeos sim record`).
    pub file: PathBuf,
    /// Replay speed factor against the recorded schedule.
    #[arg(long, default_value_t = 1.0, conflicts_with = "max")]
    pub speed: f64,
    /// Replay as fast as the pipeline takes it (lossless delivery), to see how many times
    /// faster than real time it runs.
    #[arg(long)]
    pub max: bool,
    /// Where report.json, report.md, latency.png and the run's log go.
    #[arg(long, default_value = "out/latency")]
    pub report: PathBuf,
    /// Onboard configuration to start from (default: config/onboard.toml if present).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct LatencyReport {
    flight: String,
    speed: String,
    scans_in_flight: u64,
    odometry: u64,
    commands: u64,
    dropped_scans: u64,
    /// Commands later than one scan period after their scan.
    late_commands: u64,
    log_seconds: f64,
    /// The whole run, start-up and shutdown of the services included.
    wall_seconds: f64,
    times_real_time: f64,
    /// Per stage and end to end, corrected for coordinated omission against the scan
    /// period at this speed.
    latency_us: std::collections::BTreeMap<String, LatencyUs>,
    /// Cores, hogs and scheduling of a stress run.
    stress: Option<StressApplied>,
}

pub fn run(args: LatencyArgs) -> anyhow::Result<std::process::ExitCode> {
    run_with_stress(args, None)
}

/// The latency run, optionally inside a [`Stress`] setting (`aeos bench stress`).
pub fn run_with_stress(
    args: LatencyArgs,
    stress: Option<StressArgs>,
) -> anyhow::Result<std::process::ExitCode> {
    if !args.max && !(args.speed > 0.0 && args.speed.is_finite()) {
        anyhow::bail!("--speed must be a positive factor, got {}", args.speed);
    }
    let flight = FlightLog::open(&args.file)?;
    let summary = flight.summary();
    for needed in ["sensor/lidar", "sensor/imu", "sensor/encoder"] {
        if !summary.topics.contains_key(needed) {
            anyhow::bail!("{} has no {needed}: not a sensor log", args.file.display());
        }
    }
    let lidar = summary.topics["sensor/lidar"];
    let log_seconds = lidar.last_ns.saturating_sub(lidar.first_ns) as f64 * 1e-9;
    // A simulated flight logs one truth per scan; else one scan per 100 ms of LiDAR data.
    let scans_in_flight = summary
        .topics
        .get("sim/ground_truth")
        .map_or((log_seconds * 10.0).round() as u64, |t| t.messages);
    std::fs::create_dir_all(&args.report)
        .with_context(|| format!("cannot create {}", args.report.display()))?;
    let recorded = args.report.join("pipeline.mcap");
    let flight_path = args.file.display().to_string();
    let mut replay = vec!["replay".to_string(), flight_path.clone()];
    if args.max {
        replay.push("--max".into());
    } else {
        replay.extend(["--speed".to_string(), args.speed.to_string()]);
    }
    replay.extend(
        [
            "--restamp",
            "--wait-subscribers",
            "1",
            "--topics",
            "sensor/lidar,sensor/imu,sensor/encoder",
        ]
        .map(String::from),
    );
    let record = [
        "record",
        "--out",
        &recorded.display().to_string(),
        "--topics",
        "lio/odometry,control/motor",
        "--no-views",
    ]
    .map(String::from);
    let (_, config_path) = OnboardConfig::load_or_default(args.config.as_deref())?;
    let mut table: toml::Table = match &config_path {
        Some(path) => toml::from_str(&std::fs::read_to_string(path)?)
            .with_context(|| format!("invalid {}", path.display()))?,
        None => toml::Table::new(),
    };
    // The replay starts last, once the stages and the recorder are up; its end ends the run.
    let services: Vec<toml::Value> = STAGES
        .iter()
        .map(|name| service_entry(name, None, false))
        .chain([
            service_entry("record", Some(&record), false),
            service_entry("replay", Some(&replay), true),
        ])
        .collect();
    table.insert("services".into(), toml::Value::Array(services));
    let path = args.report.join("onboard.toml");
    std::fs::write(&path, toml::to_string(&table)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    let config = OnboardConfig::load(&path)?;
    let mut bus = BusConfig::from_env();
    if std::env::var_os("AEOS_DOMAIN").is_none() {
        bus.domain = format!("latency{}", std::process::id());
    }
    if args.max {
        bus.delivery = aeos_bus::Delivery::Lossless;
    }
    let bar = ProgressBar::new(scans_in_flight.max(1));
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} replaying [{bar:30}] {pos}/{len} commands ({elapsed})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let mut tick = |statuses: &StatusTable| {
        if let Some(s) = statuses.get("controller") {
            bar.set_position(s.messages_out);
        }
    };
    let stress = stress.as_ref().map(Stress::start).transpose()?;
    let started = Instant::now();
    let ran = run_with(&config, Some(&path), bus, Progress::Callback(&mut tick));
    let wall_seconds = started.elapsed().as_secs_f64();
    let stress_applied = stress.map(|s| {
        let applied = s.applied.clone();
        s.stop();
        applied
    });
    ran?;
    bar.finish_and_clear();

    let period_us = if args.max {
        None
    } else {
        Some((100_000.0 / args.speed) as u64)
    };
    let mut latencies = StageLatencies::new(period_us, Some(period_us.unwrap_or(100_000)));
    let (mut odometry, mut commands) = (0u64, 0u64);
    let log = FlightLog::open(&recorded)?;
    let mut buf = MessageBuf::new(MessageKind::MotorCommand);
    for record in log.raw_records(Some(&[MessageKind::MotorCommand, MessageKind::Odometry])) {
        let record = record?;
        buf.fill(record.kind, &record.data);
        if let Some(c) = buf.view::<MotorCommand>() {
            latencies.add(c);
            commands += 1;
        } else if buf.view::<Odometry>().is_some() {
            odometry += 1;
        }
    }
    let report = LatencyReport {
        flight: flight_path,
        speed: if args.max {
            "max".into()
        } else {
            format!("{}x", args.speed)
        },
        scans_in_flight,
        odometry,
        commands,
        dropped_scans: scans_in_flight.saturating_sub(commands),
        late_commands: latencies.late,
        log_seconds,
        wall_seconds,
        times_real_time: log_seconds / wall_seconds.max(1e-9),
        latency_us: latencies.summary(),
        stress: stress_applied,
    };
    std::fs::write(
        args.report.join("report.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    let markdown = to_markdown(&report);
    std::fs::write(args.report.join("report.md"), &markdown)?;
    if let Err(e) = draw(&report, &args.report.join("latency.png")) {
        tracing::warn!("latency.png not drawn: {e:#}");
    }
    println!("{markdown}");
    println!(
        "wrote {}/{{report.json, report.md, latency.png}}",
        args.report.display()
    );
    Ok(std::process::ExitCode::SUCCESS)
}

fn to_markdown(r: &LatencyReport) -> String {
    let stress = r.stress.as_ref().map_or(String::new(), |s| {
        format!(
            " under stress (cores {:?}, {} CPU hog(s), {} memory hog(s), {})",
            s.cpus,
            s.cpu_hogs,
            s.memory_hogs,
            if s.realtime {
                "SCHED_FIFO"
            } else {
                "normal priority"
            }
        )
    });
    let mut s = format!(
        "{} at {}{stress}: {} scans in the flight, {} odometry, {} commands, {} dropped, {} later than a scan period; {:.1} s of log in {:.1} s ({:.2}x real time)\n\n",
        r.flight, r.speed, r.scans_in_flight, r.odometry, r.commands, r.dropped_scans, r.late_commands,
        r.log_seconds, r.wall_seconds, r.times_real_time
    );
    s.push_str("| stage | n | p50 us | p90 us | p99 us | p99.9 us | max us |\n|---|---:|---:|---:|---:|---:|---:|\n");
    let order = [
        "ingest",
        "lio",
        "panorama",
        "uncertainty",
        "controller",
        END_TO_END,
    ];
    for name in order {
        if let Some(l) = r.latency_us.get(name) {
            s.push_str(&format!(
                "| {name} | {} | {} | {} | {} | {} | {} |\n",
                l.n, l.p50, l.p90, l.p99, l.p999, l.max
            ));
        }
    }
    s
}

/// One row per stage: dots at p50, p90, p99, p99.9 and max on a log time axis
/// (10 us .. 1 s), darker for higher percentiles.
fn draw(r: &LatencyReport, path: &Path) -> anyhow::Result<()> {
    let order = [
        "ingest",
        "lio",
        "panorama",
        "uncertainty",
        "controller",
        END_TO_END,
    ];
    let (width, row) = (900.0, 40.0);
    let mut canvas = Canvas::fit(
        (0.0, 0.0),
        (width, row * order.len() as f64),
        900,
        [250, 250, 250],
    );
    let x = |us: u64| ((us.max(10) as f64).log10() - 1.0) / 5.0 * width;
    for decade in 1..=6 {
        let at = (decade - 1) as f64 / 5.0 * width;
        canvas.polyline(
            &[(at, 0.0), (at, row * order.len() as f64)],
            0,
            [200, 200, 200],
        );
    }
    for (i, name) in order.iter().enumerate() {
        let Some(l) = r.latency_us.get(*name) else {
            continue;
        };
        let y = row * (order.len() - i) as f64 - row / 2.0;
        canvas.polyline(&[(x(l.p50), y), (x(l.max), y)], 1, [120, 120, 120]);
        for (k, v) in [l.p50, l.p90, l.p99, l.p999, l.max].into_iter().enumerate() {
            canvas.dot(x(v), y, 5, colormap(k as f64 / 4.0));
        }
    }
    canvas.save_png(path)
}
