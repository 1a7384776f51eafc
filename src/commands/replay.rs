use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use aeos_bus::{Bus, BusConfig};
use aeos_replay::{replay_into, FlightLog, ReplayOptions, Speed};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::split_topics;

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The MCAP flight log to play.
    pub file: PathBuf,
    /// Time factor: 2 plays twice as fast as recorded.
    #[arg(long, default_value_t = 1.0, conflicts_with = "max")]
    pub speed: f64,
    /// As fast as the subscribers take it (set AEOS_DELIVERY=lossless on every process to lose nothing).
    #[arg(long)]
    pub max: bool,
    /// Start over at the end, time continuing.
    #[arg(long = "loop")]
    pub looped: bool,
    /// Stop after this many seconds of log time (with --loop: a soak of that length).
    #[arg(long)]
    pub for_seconds: Option<f64>,
    /// Topics to play, comma separated or repeated (default: every raw topic in the file).
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Wait for this many subscribers on every played topic before starting (0: don't wait).
    #[arg(long, default_value_t = 1)]
    pub wait_subscribers: usize,
    /// Seconds to wait for them.
    #[arg(long, default_value_t = 10.0)]
    pub wait_timeout_s: f64,
    /// Overwrite each message's source stamp with its publish time (for latency runs).
    #[arg(long)]
    pub restamp: bool,
    /// Send sensor/lidar and sensor/imu as a Livox Mid-360 does, UDP datagrams from its
    /// ports on 127.0.0.1 to the host ports of `[livox]`, for `aeos service livox`.
    #[arg(long)]
    pub livox_udp: bool,
    /// Onboard configuration whose `[livox]` ports `--livox-udp` uses (default:
    /// config/onboard.toml if present).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn run(mut args: ReplayArgs) -> anyhow::Result<ExitCode> {
    args.file = crate::commands::bag_input::flight_path(&args.file)?;
    let speed = if args.max {
        Speed::Max
    } else if args.speed > 0.0 && args.speed.is_finite() {
        Speed::Factor(args.speed)
    } else {
        anyhow::bail!("--speed must be a positive factor, got {}", args.speed);
    };
    let log = FlightLog::open(&args.file)?;
    let names = split_topics(&args.topics);
    let topics = if names.is_empty() {
        None
    } else {
        Some(log.resolve_topics(&names)?)
    };
    let bus = Bus::open(BusConfig::from_env(), "replay")?;
    let options = ReplayOptions {
        speed,
        looped: args.looped,
        stop_after: match args.for_seconds {
            None => None,
            Some(s) if s > 0.0 && s.is_finite() => Some(Duration::from_secs_f64(s)),
            Some(s) => anyhow::bail!("--for-seconds must be a positive number, got {s}"),
        },
        topics,
        wait_subscribers: args.wait_subscribers,
        wait_timeout: Duration::from_secs_f64(args.wait_timeout_s.max(0.0)),
        restamp: args.restamp,
        ..ReplayOptions::default()
    };
    let bar = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{spinner} replay [{bar:30}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let looped = args.looped;
    let sinks = if args.livox_udp {
        let (config, _) =
            crate::onboard_config::OnboardConfig::load_or_default(args.config.as_deref())?;
        crate::services::livox_sink::livox_sinks(&config.livox)?
    } else {
        Vec::new()
    };
    let report = replay_into(&bus, &log, &options, sinks, &mut |p| {
        let fraction = if p.log_total_s > 0.0 {
            p.log_done_s / p.log_total_s
        } else {
            0.0
        };
        let position = if looped {
            (fraction.fract() * 1000.0) as u64
        } else {
            (fraction * 1000.0) as u64
        };
        bar.set_position(position.min(1000));
        bar.set_message(format!(
            "{:.1} / {:.1} s log time, {} messages",
            p.log_done_s, p.log_total_s, p.published
        ));
    })?;
    bar.finish_and_clear();
    for (topic, count) in &report.per_topic {
        println!("{topic:<22} {count:>8}");
    }
    println!(
        "published {} messages covering {:.2} s in {:.2} s ({:.1}x real time); {} late (> 1 ms), max lateness {:.0} us; {} skipped; {} dropped by full subscribers",
        report.published,
        report.log_span_s,
        report.wall_s,
        report.speedup(),
        report.late,
        report.max_late_us,
        report.skipped,
        report.dropped
    );
    if report.errors.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        super::print_errors(&report.errors);
        eprintln!(
            "error: {} problem(s) in {}; what was readable was published",
            report.errors.len(),
            args.file.display()
        );
        Ok(ExitCode::from(2))
    }
}
