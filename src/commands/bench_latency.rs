//! `aeos bench latency FLIGHT.mcap`: the onboard stages under the supervisor, the flight
//! replayed into them on its recorded schedule, and every stage's latency from the motor
//! commands' traces. `--transport copy` moves every message through Unix sockets instead of
//! iceoryx2 shared memory; `--transport both` runs the flight both ways and compares. Both
//! need a build with the `copy-transport` feature.

use std::path::{Path, PathBuf};
use std::time::Instant;

use aeos_bus::{BusConfig, Transport};
use aeos_replay::{FlightLog, MessageBuf};
use aeos_types::{MessageKind, MotorCommand, Odometry};
use anyhow::Context;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::commands::fly::processes::{service_entry, STAGES};
use crate::commands::latency_stats::{LatencyUs, StageLatencies, END_TO_END};
use crate::commands::stress::{Stress, StressApplied, StressArgs};
use crate::onboard_config::OnboardConfig;
use crate::supervisor::{run_with, CpuWakeLatency, Progress, StatusTable};

#[derive(Debug, Args)]
pub struct LatencyArgs {
    /// A sensor log: sensor/lidar, sensor/imu, sensor/encoder (e.g. from `aeos sim record`).
    #[arg(required_unless_present = "scenes")]
    pub file: Option<PathBuf>,
    /// In place of a log: a flight of each of these scenes (`all`: the eight), recorded
    /// once into --flights and reused, each replayed in turn; one table of every scene.
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["file", "soak_seconds"])]
    pub scenes: Vec<String>,
    /// With --scenes: rounds over the scenes (each scene once a round, so that the
    /// machine's drift spreads over all of them); the table gives the median and the
    /// spread of the rounds.
    #[arg(long, default_value_t = 1, requires = "scenes")]
    pub runs: u32,
    /// With --scenes: seconds of each recorded flight (fixed-fast, noise seed 1).
    #[arg(long, default_value_t = 60.0, requires = "scenes")]
    pub seconds: f64,
    /// With --scenes: where the recorded flights are kept and looked for.
    #[arg(long, default_value = "out/latency-flights", requires = "scenes")]
    pub flights: PathBuf,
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
    /// How the processes exchange messages: iceoryx2 zero-copy, copies through Unix
    /// sockets, or both one after the other (zero-copy first) with a side-by-side table
    /// (copy and both need a build with `--features copy-transport`).
    #[arg(long, value_enum, default_value_t = TransportChoice::ZeroCopy)]
    pub transport: TransportChoice,
    /// Through the hardware links: the LiDAR and IMU replayed as Mid-360 datagrams on
    /// loopback into `aeos service livox`, and the commands through `aeos service rotor`
    /// over a pseudo-terminal to a simulated MCU. Adds `source_to_serial`: from a
    /// datagram's arrival to its command written on the serial line.
    #[arg(long)]
    pub links: bool,
    /// A soak: the flight replayed in a loop for this many seconds of log time. The report
    /// adds the first and the last 10 minutes side by side (a sixth of the soak each, when
    /// it is shorter than an hour).
    #[arg(long, conflicts_with = "max")]
    pub soak_seconds: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TransportChoice {
    ZeroCopy,
    Copy,
    Both,
}

impl TransportChoice {
    fn runs(self) -> &'static [Transport] {
        match self {
            TransportChoice::ZeroCopy => &[Transport::ZeroCopy],
            TransportChoice::Copy => &[Transport::Copy],
            TransportChoice::Both => &[Transport::ZeroCopy, Transport::Copy],
        }
    }
}

#[derive(Debug, Serialize)]
pub(crate) struct LatencyReport {
    flight: String,
    speed: String,
    /// `zero-copy` (iceoryx2) or `copy` (Unix sockets).
    transport: &'static str,
    scans_in_flight: u64,
    odometry: u64,
    commands: u64,
    pub(crate) dropped_scans: u64,
    /// Commands later than one scan period after their scan.
    pub(crate) late_commands: u64,
    log_seconds: f64,
    /// The whole run, start-up and shutdown of the services included.
    wall_seconds: f64,
    times_real_time: f64,
    /// Per stage and end to end, corrected for coordinated omission against the scan
    /// period at this speed.
    pub(crate) latency_us: std::collections::BTreeMap<String, LatencyUs>,
    /// A soak's first and last windows, each like `latency_us`.
    #[serde(skip_serializing_if = "Option::is_none")]
    windows: Option<SoakWindows>,
    /// Cores, hogs and scheduling of a stress run.
    stress: Option<StressApplied>,
    /// Deliveries the services' publishers gave up and sequence gaps their subscribers saw,
    /// summed over the services (from their last status).
    pub(crate) bus_drops: u64,
    bus_gaps: u64,
    /// Whether idle CPUs were held to a short wake-up ([supervisor]
    /// max_cpu_wake_latency_us).
    cpu_idle: String,
}

/// `--transport both`: the two runs and copy / zero-copy per stage.
#[derive(Debug, Serialize)]
struct ComparisonReport<'a> {
    flight: String,
    speed: String,
    zero_copy: &'a LatencyReport,
    copy: &'a LatencyReport,
    copy_over_zero_copy: std::collections::BTreeMap<String, Ratios>,
}

#[derive(Debug, Serialize)]
struct Ratios {
    p50: f64,
    p99: f64,
    max: f64,
}

/// What one run needs of the flight.
struct Flight {
    path: PathBuf,
    scans: u64,
    log_seconds: f64,
}

pub fn run(args: LatencyArgs) -> anyhow::Result<std::process::ExitCode> {
    run_with_stress(args, None)
}

/// The latency run, optionally inside a [`Stress`] setting (`aeos bench stress`).
pub fn run_with_stress(
    args: LatencyArgs,
    stress: Option<StressArgs>,
) -> anyhow::Result<std::process::ExitCode> {
    if !args.scenes.is_empty() {
        return crate::commands::bench_latency_scenes::run(&args, stress.as_ref());
    }
    let file = args
        .file
        .as_deref()
        .context("a flight log to replay, or --scenes")?;
    let file = crate::commands::bag_input::flight_path(file)?;
    crate::out_dir::prepare(&args.report, "--report")?;
    measure(&args, &file, &args.report, stress.as_ref())?;
    Ok(std::process::ExitCode::SUCCESS)
}

/// The runs of `file` (one per transport) into `report`, whose reports are written there;
/// returns them.
pub(crate) fn measure(
    args: &LatencyArgs,
    file: &Path,
    report_dir: &Path,
    stress: Option<&StressArgs>,
) -> anyhow::Result<Vec<LatencyReport>> {
    if args.transport.runs().iter().any(|t| !t.is_built()) {
        anyhow::bail!(
            "--transport copy and --transport both need the copy transport, which this build \
             of aeos leaves out: build it with `cargo build --release --features copy-transport`"
        );
    }
    let speed_ok = args.speed > 0.0 && args.speed.is_finite();
    if !args.max && !speed_ok {
        anyhow::bail!("--speed must be a positive factor, got {}", args.speed);
    }
    let log = FlightLog::open(file)?;
    let summary = log.summary();
    for needed in ["sensor/lidar", "sensor/imu", "sensor/encoder"] {
        if !summary.topics.contains_key(needed) {
            anyhow::bail!("{} has no {needed}: not a sensor log", file.display());
        }
    }
    let lidar = summary.topics["sensor/lidar"];
    let log_seconds = lidar.last_ns.saturating_sub(lidar.first_ns) as f64 * 1e-9;
    // A simulated flight logs one truth per scan; else one scan per 100 ms of LiDAR data.
    let scans = summary
        .topics
        .get("sim/ground_truth")
        .map_or((log_seconds * 10.0).round() as u64, |t| t.messages);
    let (scans, log_seconds) = match args.soak_seconds {
        None => (scans, log_seconds),
        Some(soak) if soak > 0.0 && soak.is_finite() => {
            // Each pass adds 0.1 s between the end and the next start.
            let passes = soak / (log_seconds + 0.1);
            ((scans as f64 * passes).floor() as u64, soak)
        }
        Some(soak) => anyhow::bail!("--soak-seconds must be a positive number, got {soak}"),
    };
    let flight = Flight {
        path: file.to_path_buf(),
        scans,
        log_seconds,
    };
    let runs = args.transport.runs();
    let mut reports = Vec::new();
    for &transport in runs {
        // One run keeps the report directory's layout; two get one directory each.
        let dir = if runs.len() == 1 {
            report_dir.to_path_buf()
        } else {
            report_dir.join(transport.as_str())
        };
        let report = run_one(args, &flight, transport, &dir, stress)?;
        // The scans' period at this replay speed (none as fast as it goes).
        let period_ms = (!args.max).then(|| 100.0 / args.speed);
        write_report(&report, period_ms, &dir)?;
        reports.push(report);
    }
    // With both transports, the two side by side (each run's own report is written).
    if let [zero_copy, copy] = &reports[..] {
        let comparison = compare(zero_copy, copy);
        std::fs::write(
            report_dir.join("report.json"),
            serde_json::to_string_pretty(&comparison)?,
        )?;
        let markdown = comparison_markdown(&comparison);
        std::fs::write(report_dir.join("report.md"), &markdown)?;
        println!("{markdown}");
        println!(
            "wrote {}/{{report.json, report.md}} and each run's report in zero-copy/ and copy/",
            report_dir.display()
        );
    }
    Ok(reports)
}

/// One latency run of the flight over `transport`, its recording and onboard.toml in `dir`.
fn run_one(
    args: &LatencyArgs,
    flight: &Flight,
    transport: Transport,
    dir: &Path,
    stress: Option<&StressArgs>,
) -> anyhow::Result<LatencyReport> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let scans_in_flight = flight.scans;
    let recorded = dir.join("pipeline.mcap");
    let flight_path = flight.path.display().to_string();
    let mut replay = vec!["replay".to_string(), flight_path.clone()];
    if args.max {
        replay.push("--max".into());
    } else {
        replay.extend(["--speed".to_string(), args.speed.to_string()]);
    }
    if let Some(soak) = args.soak_seconds {
        replay.extend([
            "--loop".to_string(),
            "--for-seconds".to_string(),
            soak.to_string(),
        ]);
    }
    let path = dir.join("onboard.toml");
    if args.links {
        replay.extend([
            "--livox-udp".to_string(),
            "--config".to_string(),
            path.display().to_string(),
        ]);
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
    let rotor_latency = dir.join("rotor-latency.json");
    let _rotor_end = if args.links {
        let link = dir.join("rotor-pty");
        links_sections(&mut table, &link, &rotor_latency)?;
        let _ = std::fs::remove_file(&rotor_latency);
        Some(crate::services::sim_rotor_link::SimRotorLink::start(&link)?)
    } else {
        None
    };
    let drivers: &[&str] = if args.links { &["livox", "rotor"] } else { &[] };
    // The replay starts last, once the stages and the recorder are up; its end ends the run.
    let services: Vec<toml::Value> = STAGES
        .iter()
        .chain(drivers)
        .map(|name| service_entry(name, None, false))
        .chain([
            service_entry("record", Some(&record), false),
            service_entry("replay", Some(&replay), true),
        ])
        .collect();
    table.insert("services".into(), toml::Value::Array(services));
    let log = aeos_replay::FlightLog::open(&flight.path)?;
    if let Some(sensor) = crate::commands::log_sensor::sensor_section(&log)? {
        table.insert("sensor".into(), sensor);
    }
    std::fs::write(&path, toml::to_string(&table)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    let config = OnboardConfig::load(&path)?;
    let mut bus = BusConfig::from_env();
    if std::env::var_os("AEOS_DOMAIN").is_none() {
        let suffix = match (transport, args.links) {
            (Transport::ZeroCopy, false) => "",
            (Transport::Copy, false) => "c",
            (Transport::ZeroCopy, true) => "l",
            (Transport::Copy, true) => "cl",
        };
        bus.domain = format!("latency{}{suffix}", std::process::id());
    }
    if args.max {
        bus.delivery = aeos_bus::Delivery::Lossless;
    }
    bus.transport = transport;
    let bar = ProgressBar::new(scans_in_flight.max(1));
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} replaying ({}) [{{bar:30}}] {{pos}}/{{len}} commands ({{elapsed}})",
            transport.as_str()
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let (mut bus_drops, mut bus_gaps) = (0u64, 0u64);
    let mut tick = |statuses: &StatusTable| {
        if let Some(s) = statuses.get("controller") {
            bar.set_position(s.messages_out);
        }
        let known = STAGES
            .iter()
            .copied()
            .chain(["record", "replay", "livox", "rotor"]);
        let reported: Vec<_> = known.filter_map(|name| statuses.get(name)).collect();
        bus_drops = reported.iter().map(|s| s.drops).sum();
        bus_gaps = reported.iter().map(|s| s.sequence_gaps).sum();
    };
    let stress = stress.map(Stress::start).transpose()?;
    // The supervisor holds the request; this only finds out what it will hold.
    let cpu_idle = CpuWakeLatency::probe(
        config.supervisor.max_cpu_wake_latency_us,
        crate::supervisor::realtime::stages_would_run_realtime(config.supervisor.realtime_priority),
    )
    .describe();
    let started = Instant::now();
    let ran = run_with(&config, Some(&path), bus, Progress::Callback(&mut tick));
    let wall_seconds = started.elapsed().as_secs_f64();
    let stress_applied = stress.map(|s| {
        let applied = s.applied.clone();
        s.stop();
        applied
    });
    let outcome = ran?;
    bar.finish_and_clear();
    for fault in &outcome.faults {
        tracing::warn!("a stage faulted during the measurement, which includes it: {fault}");
    }

    let period_us = if args.max {
        None
    } else {
        Some((100_000.0 / args.speed) as u64)
    };
    let mut latencies = StageLatencies::new(period_us, Some(period_us.unwrap_or(100_000)));
    let (mut odometry, mut commands) = (0u64, 0u64);
    let log = FlightLog::open(&recorded)?;
    let mut buf = MessageBuf::new(MessageKind::MotorCommand);
    // For a soak: each command's scan time, to take the first and last windows apart.
    let mut timed: Vec<(u64, MotorCommand)> = Vec::new();
    for record in log.raw_records(Some(&[MessageKind::MotorCommand, MessageKind::Odometry])) {
        let record = record?;
        buf.fill(record.kind, &record.data);
        if let Some(c) = buf.view::<MotorCommand>() {
            latencies.add(c);
            commands += 1;
            if args.soak_seconds.is_some() {
                if let Some(source) = c.trace.stamp_of(aeos_types::Stage::Source) {
                    timed.push((source, *c));
                }
            }
        } else if buf.view::<Odometry>().is_some() {
            odometry += 1;
        }
    }
    let windows = args
        .soak_seconds
        .map(|soak| soak_windows(&timed, soak, period_us));
    let mut latency_us = latencies.summary();
    if args.links {
        match read_rotor_latency(&rotor_latency) {
            Ok(serial) => {
                latency_us.insert("source_to_serial".to_string(), serial);
            }
            Err(e) => tracing::warn!("no source_to_serial latency: {e:#}"),
        }
    }
    Ok(LatencyReport {
        flight: flight_path,
        speed: if args.max {
            "max".into()
        } else {
            format!("{}x", args.speed)
        },
        transport: transport.as_str(),
        scans_in_flight,
        odometry,
        commands,
        dropped_scans: scans_in_flight.saturating_sub(commands),
        late_commands: latencies.late,
        log_seconds: flight.log_seconds,
        wall_seconds,
        times_real_time: flight.log_seconds / wall_seconds.max(1e-9),
        latency_us,
        windows,
        stress: stress_applied,
        bus_drops,
        bus_gaps,
        cpu_idle,
    })
}

#[derive(Debug, Serialize)]
struct SoakWindows {
    window_s: f64,
    first: std::collections::BTreeMap<String, LatencyUs>,
    last: std::collections::BTreeMap<String, LatencyUs>,
}

/// The latencies of the commands of the soak's first and last `window` (10 minutes, or a
/// sixth of a shorter soak), by the time of their scan.
fn soak_windows(timed: &[(u64, MotorCommand)], soak_s: f64, period_us: Option<u64>) -> SoakWindows {
    let window_s = 600f64.min(soak_s / 6.0);
    let window_ns = (window_s * 1e9) as u64;
    let (start, end) = match (timed.first(), timed.last()) {
        (Some(a), Some(b)) => (a.0, b.0),
        _ => (0, 0),
    };
    let part = |from: u64, to: u64| {
        let mut l = StageLatencies::new(period_us, Some(period_us.unwrap_or(100_000)));
        for (_, c) in timed.iter().filter(|(t, _)| *t >= from && *t <= to) {
            l.add(c);
        }
        l.summary()
    };
    SoakWindows {
        window_s,
        first: part(start, start + window_ns),
        last: part(end.saturating_sub(window_ns), end),
    }
}

/// `[livox]` on loopback with ports of this run's own, and `[rotor]` on the simulated MCU's
/// pseudo-terminal, forwarding only (the replay carries the encoder).
fn links_sections(table: &mut toml::Table, link: &Path, report: &Path) -> anyhow::Result<()> {
    let base = 22_000 + (std::process::id() % 1500) as i64 * 6;
    let mut livox = toml::Table::new();
    for (key, value) in [
        ("lidar_ip", "127.0.0.1"),
        ("host_ip", "127.0.0.1"),
        ("bind_ip", "127.0.0.1"),
    ] {
        livox.insert(key.into(), value.into());
    }
    let ports = [
        "point_data_port",
        "imu_data_port",
        "command_port",
        "lidar_command_port",
        "lidar_point_data_port",
        "lidar_imu_data_port",
    ];
    for (k, key) in ports.iter().enumerate() {
        livox.insert((*key).into(), (base + k as i64).into());
    }
    // The replay binds the sensor's side after the driver has started: keep asking.
    livox.insert("command_attempts".into(), 40.into());
    table.insert("livox".into(), livox.into());
    let mut rotor = match table.remove("rotor") {
        Some(toml::Value::Table(t)) => t,
        _ => toml::Table::new(),
    };
    rotor.insert("port".into(), link.display().to_string().into());
    rotor.insert("publish_samples".into(), false.into());
    rotor.insert("latency_report".into(), report.display().to_string().into());
    table.insert("rotor".into(), rotor.into());
    Ok(())
}

fn read_rotor_latency(path: &Path) -> anyhow::Result<LatencyUs> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let value: serde_json::Value = serde_json::from_str(&text)?;
    let serial = &value["source_to_serial_us"];
    let field = |name: &str| {
        serial[name]
            .as_u64()
            .with_context(|| format!("{} has no {name}", path.display()))
    };
    Ok(LatencyUs {
        n: field("n")?,
        p50: field("p50")?,
        p90: field("p90")?,
        p99: field("p99")?,
        p999: field("p999")?,
        max: field("max")?,
    })
}

/// report.json, report.md and latency.png of one run in `dir`; prints the markdown.
fn write_report(report: &LatencyReport, period_ms: Option<f64>, dir: &Path) -> anyhow::Result<()> {
    std::fs::write(
        dir.join("report.json"),
        serde_json::to_string_pretty(report)?,
    )?;
    let markdown = to_markdown(report);
    std::fs::write(dir.join("report.md"), &markdown)?;
    if let Err(e) = draw(report, period_ms, &dir.join("latency.png")) {
        tracing::warn!("latency.png not drawn: {e:#}");
    }
    println!("{markdown}");
    println!(
        "wrote {}/{{report.json, report.md, latency.png}}",
        dir.display()
    );
    Ok(())
}

/// The stages in chain order, end to end, and (with `--links`) serial.
pub(crate) const ORDER: [&str; 7] = [
    "ingest",
    "lio",
    "panorama",
    "uncertainty",
    "controller",
    END_TO_END,
    // `--links`: a datagram's arrival to its command on the serial line.
    "source_to_serial",
];

fn compare<'a>(zero_copy: &'a LatencyReport, copy: &'a LatencyReport) -> ComparisonReport<'a> {
    let ratio = |c: u64, z: u64| (c as f64 / z.max(1) as f64 * 100.0).round() / 100.0;
    let copy_over_zero_copy = ORDER
        .iter()
        .filter_map(|name| {
            let (z, c) = (
                zero_copy.latency_us.get(*name)?,
                copy.latency_us.get(*name)?,
            );
            Some((
                name.to_string(),
                Ratios {
                    p50: ratio(c.p50, z.p50),
                    p99: ratio(c.p99, z.p99),
                    max: ratio(c.max, z.max),
                },
            ))
        })
        .collect();
    ComparisonReport {
        flight: zero_copy.flight.clone(),
        speed: zero_copy.speed.clone(),
        zero_copy,
        copy,
        copy_over_zero_copy,
    }
}

fn comparison_markdown(c: &ComparisonReport) -> String {
    let runs = [&c.zero_copy, &c.copy].map(|r| {
        format!(
            "{}: {} commands of {} scans, {} dropped scans, {} bus drops, {} gaps, {} late",
            r.transport,
            r.commands,
            r.scans_in_flight,
            r.dropped_scans,
            r.bus_drops,
            r.bus_gaps,
            r.late_commands
        )
    });
    let mut s = format!(
        "{} at {}, zero-copy (iceoryx2) then copy (Unix sockets), latency in us and copy / zero-copy:\n{}\n{}\n\n",
        c.flight, c.speed, runs[0], runs[1]
    );
    s.push_str("| stage | p50 zero-copy | p50 copy | x | p99 zero-copy | p99 copy | x | max zero-copy | max copy | x |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for name in ORDER {
        let (Some(z), Some(k), Some(r)) = (
            c.zero_copy.latency_us.get(name),
            c.copy.latency_us.get(name),
            c.copy_over_zero_copy.get(name),
        ) else {
            continue;
        };
        s.push_str(&format!(
            "| {name} | {} | {} | {:.2} | {} | {} | {:.2} | {} | {} | {:.2} |\n",
            z.p50, k.p50, r.p50, z.p99, k.p99, r.p99, z.max, k.max, r.max
        ));
    }
    s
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
        "{} at {} over {}{stress}, {}: {} scans in the flight, {} odometry, {} commands, {} dropped, {} later than a scan period, {} bus drops, {} sequence gaps; {:.1} s of log in {:.1} s ({:.2}x real time)\n\n",
        r.flight, r.speed, r.transport, r.cpu_idle, r.scans_in_flight, r.odometry, r.commands, r.dropped_scans, r.late_commands,
        r.bus_drops, r.bus_gaps, r.log_seconds, r.wall_seconds, r.times_real_time
    );
    s.push_str("| stage | n | p50 us | p90 us | p99 us | p99.9 us | max us |\n|---|---:|---:|---:|---:|---:|---:|\n");
    let order = ORDER;
    for name in order {
        if let Some(l) = r.latency_us.get(name) {
            s.push_str(&format!(
                "| {name} | {} | {} | {} | {} | {} | {} |\n",
                l.n, l.p50, l.p90, l.p99, l.p999, l.max
            ));
        }
    }
    if let Some(w) = &r.windows {
        s.push_str(&format!(
            "\nSoak: the first and the last {:.0} s side by side\n\n| stage | first p50 us | first p99 us | last p50 us | last p99 us | first n | last n |\n|---|---:|---:|---:|---:|---:|---:|\n",
            w.window_s
        ));
        for name in ORDER {
            if let (Some(a), Some(b)) = (w.first.get(name), w.last.get(name)) {
                s.push_str(&format!(
                    "| {name} | {} | {} | {} | {} | {} | {} |\n",
                    a.p50, a.p99, b.p50, b.p99, a.n, b.n
                ));
            }
        }
    }
    s
}

/// `v` to three significant digits: 0.166, 2.61, 18.8, 105.
fn significant(v: f64) -> String {
    let decimals = (2 - v.abs().max(1e-9).log10().floor() as i32).max(0) as usize;
    crate::plots::fixed(v, decimals)
}

/// What a stage is called on its row.
fn stage_label(name: &str) -> &str {
    if name == END_TO_END {
        "end to end"
    } else {
        name
    }
}

/// A latency percentile's name and how to read it from a stage's figures.
type Mark = (&'static str, fn(&LatencyUs) -> u64);
/// One row per stage on a log latency axis in ms: markers at p50, p90, p99, p99.9 and max
/// joined by a line, the p50 and p99 written beside, and the scan period for reference.
fn draw(r: &LatencyReport, period_ms: Option<f64>, path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    use plotters::style::text_anchor::{HPos, Pos, VPos};

    use crate::plots::{axis, short, ticks, titled, viridis, MARGIN, X_LABEL_AREA};

    let rows: Vec<(&str, &LatencyUs)> = ORDER
        .iter()
        .filter_map(|name| Some((*name, r.latency_us.get(*name)?)))
        .collect();
    if rows.is_empty() {
        anyhow::bail!("no stage latency to draw");
    }
    let ms = |us: u64| us.max(1) as f64 * 1e-3;
    let smallest = rows
        .iter()
        .map(|(_, l)| ms(l.p50))
        .fold(f64::INFINITY, f64::min);
    let largest = rows
        .iter()
        .map(|(_, l)| ms(l.max))
        .chain(period_ms)
        .fold(0.0, f64::max);
    // Whole decades, with one to spare on the right for the values written there.
    let (lo_decade, hi_decade) = (
        smallest.log10().floor() as i32,
        (largest * 10.0).log10().ceil() as i32,
    );
    let (lo, hi) = (10f64.powi(lo_decade), 10f64.powi(hi_decade));
    let n = rows.len();
    // Row i (from the top) sits at y = n - 1 - i.
    let label_of = |y: &f64| {
        let k = y.round();
        if (y - k).abs() > 1e-6 || k < 0.0 || k as usize >= n {
            return String::new();
        }
        stage_label(rows[n - 1 - k as usize].0).to_string()
    };
    // Ticks at 1, 2 and 5 of every decade.
    let x_ticks: Vec<f64> = (lo_decade..hi_decade)
        .flat_map(|e| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(e)))
        .chain([hi])
        .collect();
    let file = Path::new(&r.flight)
        .file_name()
        .map_or(r.flight.clone(), |f| f.to_string_lossy().into_owned());
    let title = format!(
        "Stage latency: {file} replayed at {} over {}",
        r.speed, r.transport
    );
    let subtitle = format!(
        "{} commands for {} scans, {} dropped, {} later than a scan period; {:.1} s of log{}",
        r.commands,
        r.scans_in_flight,
        r.dropped_scans,
        r.late_commands,
        r.log_seconds,
        if r.stress.is_some() {
            "; under stress"
        } else {
            ""
        }
    );
    let marks: [Mark; 5] = [
        ("p50", |l| l.p50),
        ("p90", |l| l.p90),
        ("p99", |l| l.p99),
        ("p99.9", |l| l.p999),
        ("max", |l| l.max),
    ];
    let height = crate::plots::TITLE_HEIGHT + 2 * MARGIN + X_LABEL_AREA + 70 * n as u32 + 20;
    const KEY: u32 = 200;
    crate::plots::draw_png(path, (1250, height), |root| {
        let rest = titled(root, &title, &subtitle)?;
        // The legend in a column of its own, so that it never hides a row.
        let (plot, key) = rest.split_horizontally(rest.dim_in_pixel().0 - KEY);
        let mut chart = ChartBuilder::on(&plot)
            .margin(MARGIN)
            .margin_right(10)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(130)
            .build_cartesian_2d(
                (lo..hi).log_scale().with_key_points(x_ticks.clone()),
                crate::plots::Ticked::new(-0.5..n as f64 - 0.5, (0..n).map(|k| k as f64).collect()),
            )?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .light_line_style(TRANSPARENT)
            .bold_line_style(crate::plots::GRID)
            .label_style(ticks())
            .axis_desc_style(axis())
            .x_desc("latency [ms] (log scale)")
            .x_label_formatter(&|v| short(*v))
            .y_label_formatter(&label_of)
            .draw()?;
        let at = |i: usize| (n - 1 - i) as f64;
        chart.draw_series(rows.iter().enumerate().map(|(i, (_, l))| {
            PathElement::new(
                vec![(ms(l.p50), at(i)), (ms(l.max), at(i))],
                RGBColor(150, 150, 150).stroke_width(3),
            )
        }))?;
        let text = ticks().pos(Pos::new(HPos::Left, VPos::Center));
        let key_row = |k: usize| (MARGIN + 14 + 26 * k as u32) as i32;
        for (k, (name, value)) in marks.iter().enumerate() {
            let colour = viridis(k as f64 / 4.0);
            chart.draw_series(
                rows.iter()
                    .enumerate()
                    .map(|(i, (_, l))| Circle::new((ms(value(l)), at(i)), 7, colour.filled())),
            )?;
            key.draw(&Circle::new((18, key_row(k)), 7, colour.filled()))?;
            key.draw(&Text::new(*name, (36, key_row(k)), text.clone()))?;
        }
        chart.draw_series(rows.iter().enumerate().map(|(i, (_, l))| {
            Text::new(
                format!(
                    "p50 {} \u{b7} p99 {} ms",
                    significant(ms(l.p50)),
                    significant(ms(l.p99))
                ),
                (ms(l.max) * 1.35, at(i)),
                ticks().pos(Pos::new(HPos::Left, VPos::Center)),
            )
        }))?;
        if let Some(period) = period_ms {
            let style = RGBColor(220, 30, 30).stroke_width(2);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(period, -0.5), (period, n as f64 - 0.5)],
                style,
            )))?;
            let y = key_row(marks.len());
            key.draw(&PathElement::new(vec![(8, y), (28, y)], style))?;
            key.draw(&Text::new(
                format!("scan period ({} ms)", short(period)),
                (36, y),
                text.clone(),
            ))?;
        }
        Ok(())
    })
}
