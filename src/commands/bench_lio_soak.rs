//! `aeos bench lio-soak`: ingest and the LIO over a flight log looped as a soak loops it
//! (each pass's times moved on, the estimator kept), offline and in lockstep, so that a
//! slowdown over the passes is the estimator's own and not the machine's. A fresh chain
//! flies each pass beside the aged one, message by message in turn, as the control
//! measured in the same milliseconds.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use aeos_ingest::IngestConfig;
use aeos_pipeline::OdometryChain;
use aeos_replay::{FlightLog, MessageBuf, TimeOrdered};
use aeos_types::clock::process_cpu_ns;
use aeos_types::{monotonic_ns, MessageKind};
use clap::Args;

use crate::commands::offline_chain::{push_record, CHAIN_INPUTS};
use crate::onboard_config::OnboardConfig;

#[derive(Debug, Args)]
pub struct LioSoakArgs {
    /// A sensor log (for example the flight `scripts/soak` loops).
    pub file: PathBuf,
    /// Passes of the log flown by the aged chain.
    #[arg(long, default_value_t = 30)]
    pub passes: u32,
    /// Onboard configuration whose `[lio]` settings are used (default: config/onboard.toml
    /// if present).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also write one row per pass as CSV here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

/// Per-scan cost of one chain over one pass: from the packet that completed a scan to the
/// LIO's estimate.
#[derive(Default)]
struct PassCost {
    wall_ms: Vec<f64>,
    cpu_ms: Vec<f64>,
    /// The update's iterations and map searches, summed over the scans.
    iterations: usize,
    associations: usize,
}

impl PassCost {
    fn push(
        &mut self,
        chain: &mut OdometryChain,
        buf: &MessageBuf,
    ) -> Result<(), aeos_pipeline::ChainError> {
        let (wall0, cpu0) = (monotonic_ns(), process_cpu_ns());
        let mut done = false;
        push_record(chain, buf, |out| {
            if let Ok((estimate, _, _)) = out.result {
                done = true;
                if let Some(update) = &estimate.update {
                    self.iterations += update.iterations;
                    self.associations += update.associations;
                }
            }
        })?;
        if done {
            self.wall_ms.push((monotonic_ns() - wall0) as f64 * 1e-6);
            self.cpu_ms.push((process_cpu_ns() - cpu0) as f64 * 1e-6);
        }
        Ok(())
    }

    fn per_scan(&self, total: usize) -> f64 {
        total as f64 / self.wall_ms.len().max(1) as f64
    }
}

/// One pass of the log through the aged chain (its times moved `offset_ns` on) and a fresh
/// chain (as recorded), message by message in turn, so that both are timed in the same
/// milliseconds.
fn fly_pass(
    log: &FlightLog,
    aged: &mut OdometryChain,
    fresh: &mut OdometryChain,
    offset_ns: u64,
) -> anyhow::Result<(PassCost, PassCost)> {
    let (mut aged_cost, mut fresh_cost) = (PassCost::default(), PassCost::default());
    let mut buf = MessageBuf::new(MessageKind::LidarPacket);
    for record in TimeOrdered::new(log.raw_records(Some(&CHAIN_INPUTS)), 1_000_000_000) {
        let record = record?;
        if !buf.fill(record.kind, &record.data) {
            anyhow::bail!("{}: a message longer than its type", record.kind.topic());
        }
        // A chain's error is a message it refused; the run goes on as `aeos lio` does.
        let _ = fresh_cost.push(fresh, &buf);
        aeos_replay::shift_message_times(record.kind, buf.bytes_mut(), offset_ns);
        let _ = aged_cost.push(aged, &buf);
    }
    Ok((aged_cost, fresh_cost))
}

pub fn run(args: LioSoakArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(args.passes >= 1, "--passes must be at least 1");
    let log = FlightLog::open(&args.file)?;
    let sensor = crate::commands::log_sensor::SensorOverride { preset: None }.resolve(&log)?;
    let (config, _) = OnboardConfig::load_or_default(args.config.as_deref())?;
    let lio = config.lio.to_config(&sensor)?;
    let summary = log.summary();
    let first_ns = summary
        .topics
        .values()
        .map(|t| t.first_ns)
        .min()
        .unwrap_or(0);
    let last_ns = summary
        .topics
        .values()
        .map(|t| t.last_ns)
        .max()
        .unwrap_or(0);
    anyhow::ensure!(
        last_ns > first_ns,
        "{}: no messages to loop",
        args.file.display()
    );
    // As the looped replay spaces its passes: the log's span and 0.1 s.
    let pass_ns = last_ns - first_ns + 100_000_000;
    let mut aged = OdometryChain::new(IngestConfig::default(), lio)?;
    println!(
        "lio-soak: {} looped {} times ({:.1} s a pass), the aged chain against a fresh one flying each pass beside it",
        args.file.display(),
        args.passes,
        pass_ns as f64 * 1e-9
    );
    let columns = [
        "pass",
        "scans",
        "voxels aged",
        "voxels fresh",
        "points aged",
        "points fresh",
        "aged p50 ms",
        "aged p99 ms",
        "aged CPU p50 ms",
        "fresh p50 ms",
        "fresh p99 ms",
        "fresh CPU p50 ms",
        "aged/fresh p50",
        "iterations per scan aged",
        "iterations per scan fresh",
        "map searches per scan aged",
        "map searches per scan fresh",
    ];
    println!("| {} |", columns.join(" | "));
    println!("|{}", "---:|".repeat(columns.len()));
    let mut csv = vec![columns.join(",").replace(' ', "_")];
    let started = Instant::now();
    for pass in 0..args.passes {
        let mut fresh = OdometryChain::new(IngestConfig::default(), lio)?;
        let (a, f) = fly_pass(&log, &mut aged, &mut fresh, u64::from(pass) * pass_ns)?;
        let p = |v: &[f64]| aeos_bench::sim_scan::percentiles(v.to_vec());
        let (aw, ac, fw, fc) = (p(&a.wall_ms), p(&a.cpu_ms), p(&f.wall_ms), p(&f.cpu_ms));
        let (aged_map, fresh_map) = (aged.lio().map(), fresh.lio().map());
        let cells = [
            pass.to_string(),
            a.wall_ms.len().to_string(),
            aged_map.voxel_count().to_string(),
            fresh_map.voxel_count().to_string(),
            aged_map.point_count().to_string(),
            fresh_map.point_count().to_string(),
            format!("{:.2}", aw.p50),
            format!("{:.2}", aw.p99),
            format!("{:.2}", ac.p50),
            format!("{:.2}", fw.p50),
            format!("{:.2}", fw.p99),
            format!("{:.2}", fc.p50),
            format!("{:.3}", aw.p50 / fw.p50.max(1e-9)),
            format!("{:.2}", a.per_scan(a.iterations)),
            format!("{:.2}", f.per_scan(f.iterations)),
            format!("{:.2}", a.per_scan(a.associations)),
            format!("{:.2}", f.per_scan(f.associations)),
        ];
        println!("| {} |", cells.join(" | "));
        csv.push(cells.join(","));
        tracing::info!(
            "pass {}/{} done, {:.0} s",
            pass + 1,
            args.passes,
            started.elapsed().as_secs_f64()
        );
    }
    if let Some(path) = &args.csv {
        std::fs::write(path, csv.join("\n") + "\n")?;
    }
    Ok(ExitCode::SUCCESS)
}
