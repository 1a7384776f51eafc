use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use aeos_bus::{kind_of_topic, Bus, BusConfig};
use aeos_replay::{record, RecordOptions, WriterOptions};
use aeos_types::ALL_TOPICS;
use clap::Args;

use super::split_topics;

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The MCAP file to write.
    #[arg(long, required_unless_present = "out_dir", conflicts_with = "out_dir")]
    pub out: Option<PathBuf>,
    /// A directory to write a new `flight-YYYYMMDDTHHMMSSZ.mcap` in (created if missing;
    /// an existing file is never replaced): for a recorder that `aeos up` restarts.
    #[arg(long)]
    pub out_dir: Option<PathBuf>,
    /// Topics to record, comma separated or repeated (default: every pipeline topic).
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Leave out the Foxglove viewing channels (raw channels only).
    #[arg(long)]
    pub no_views: bool,
    /// Onboard configuration whose `[sensor]` the log records as the sensor model (default:
    /// config/onboard.toml if present, else the default sensor).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seconds between chunk flushes: the most a killed recorder can lose.
    #[arg(long, default_value_t = 1.0)]
    pub flush_every_s: f64,
    /// Start a new file every this many seconds (`F.mcap`, then `F-2.mcap`, ...): an
    /// MCAP file's index grows with its length, so a long recording's memory grows too.
    #[arg(long)]
    pub split_every_s: Option<f64>,
}

pub fn run(args: RecordArgs) -> anyhow::Result<ExitCode> {
    let names = split_topics(&args.topics);
    let topics = if names.is_empty() {
        ALL_TOPICS
            .into_iter()
            .filter(|k| *k != aeos_types::MessageKind::ServiceStatus)
            .collect()
    } else {
        names
            .iter()
            .map(|n| kind_of_topic(n))
            .collect::<Result<Vec<_>, _>>()?
    };
    if !(args.flush_every_s > 0.0 && args.flush_every_s.is_finite()) {
        anyhow::bail!(
            "--flush-every-s must be a positive number of seconds, got {}",
            args.flush_every_s
        );
    }
    let (config, _) =
        crate::onboard_config::OnboardConfig::load_or_default(args.config.as_deref())?;
    let sensor = config.sensor_model()?;
    let out = match (args.out, args.out_dir) {
        (Some(out), _) => out,
        (None, Some(dir)) => new_flight_file(&dir)?,
        (None, None) => anyhow::bail!("give --out FILE or --out-dir DIR"),
    };
    let bus = Bus::open(BusConfig::from_env(), "record")?;
    let options = RecordOptions {
        out,
        topics,
        writer: WriterOptions {
            foxglove_views: !args.no_views,
            sensor: Some(sensor),
            ..WriterOptions::default()
        },
        flush_every: Duration::from_secs_f64(args.flush_every_s),
        service_name: "record".to_string(),
        split_every: match args.split_every_s {
            None => None,
            Some(s) if s >= 1.0 && s.is_finite() => Some(Duration::from_secs_f64(s)),
            Some(s) => anyhow::bail!("--split-every-s must be at least 1 second, got {s}"),
        },
    };
    let report = record(&bus, &options)?;
    for (topic, count) in &report.per_topic {
        println!("{topic:<22} {count:>8}");
    }
    println!(
        "recorded {} messages to {} ({} sequence gap(s))",
        report.messages,
        options.out.display(),
        report.sequence_gaps
    );
    Ok(ExitCode::SUCCESS)
}

/// A name in `dir` that no file has yet, from the UTC time: `flight-20261218T021501Z.mcap`,
/// else with `-1`, `-2`, ... The file is created here, so that two recorders never pick one.
fn new_flight_file(dir: &std::path::Path) -> anyhow::Result<PathBuf> {
    use anyhow::Context;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let stamp = chrono::Utc::now().format("%Y%m%dT%H%M%SZ");
    for n in 0..1000 {
        let name = match n {
            0 => format!("flight-{stamp}.mcap"),
            n => format!("flight-{stamp}-{n}.mcap"),
        };
        let path = dir.join(name);
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(_) => return Ok(path),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("cannot create {}", path.display())),
        }
    }
    anyhow::bail!("1000 flight logs for one second in {}", dir.display())
}
