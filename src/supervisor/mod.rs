//! `aeos up`: starts the configured services as child processes, restarts a crashed one
//! with backoff, prints a status line per service, and stops them all on Ctrl-C.

mod child;
mod domain_owner;
pub mod idle_poll;
pub mod realtime;
pub mod status_table;
pub mod wake_latency;

use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use aeos_bus::{Bus, BusConfig, Wake};
use aeos_types::ServiceStatus;

use crate::onboard_config::OnboardConfig;
pub use child::Fault;
use child::SupervisedChild;
pub use status_table::StatusTable;
pub use wake_latency::CpuWakeLatency;

/// How the supervisor shows its services while they run.
pub enum Progress<'a> {
    /// A status line per service every `status_period_s` (what `aeos up` prints).
    Lines,
    /// Called with the newest statuses about ten times a second instead, and once with
    /// the final ones (what `aeos fly` turns into a progress bar and a summary).
    Callback(&'a mut dyn FnMut(&StatusTable)),
}

/// The exit code of a run in which a service ended unasked (and was restarted).
pub const EXIT_FAULTED: u8 = 4;
/// The exit code of a run that left shared memory behind.
pub const EXIT_SHARED_MEMORY_LEFT: u8 = 3;

/// How a supervised run ended.
pub struct Outcome {
    /// False when shared memory of the domain was left behind.
    pub clean: bool,
    /// Every service exit that was not asked for, in order.
    pub faults: Vec<Fault>,
}

impl Outcome {
    /// 0, or [`EXIT_FAULTED`] after a fault, or [`EXIT_SHARED_MEMORY_LEFT`].
    pub fn exit_code(&self) -> ExitCode {
        if !self.faults.is_empty() {
            ExitCode::from(EXIT_FAULTED)
        } else if !self.clean {
            ExitCode::from(EXIT_SHARED_MEMORY_LEFT)
        } else {
            ExitCode::SUCCESS
        }
    }
}

pub fn run(
    config: &OnboardConfig,
    config_path: Option<&Path>,
    bus_config: BusConfig,
) -> anyhow::Result<ExitCode> {
    let outcome = run_with(config, config_path, bus_config, Progress::Lines)?;
    if !outcome.faults.is_empty() {
        println!("[up] {} fault(s):", outcome.faults.len());
        for fault in &outcome.faults {
            println!("[up]   {fault}");
        }
    }
    Ok(outcome.exit_code())
}

pub fn run_with(
    config: &OnboardConfig,
    config_path: Option<&Path>,
    bus_config: BusConfig,
    mut progress: Progress<'_>,
) -> anyhow::Result<Outcome> {
    let _owner = domain_owner::DomainOwner::claim(&bus_config.domain)?;
    let exe = std::env::current_exe()?;
    let realtime = realtime::stages_may_run_realtime(config.supervisor.realtime_priority);
    let _wake_latency =
        CpuWakeLatency::request(config.supervisor.max_cpu_wake_latency_us, realtime);
    let mut children: Vec<SupervisedChild> = config
        .services
        .iter()
        .map(|entry| {
            SupervisedChild::new(
                entry,
                config_path,
                &exe,
                &bus_config,
                &config.supervisor,
                realtime,
            )
        })
        .collect();
    let period = Duration::from_secs_f64(config.supervisor.status_period_s.max(0.05));
    {
        let bus = Bus::open(bus_config.clone(), "supervisor")?;
        let statuses = bus.subscriber::<ServiceStatus>()?;
        let waiter = bus.waiter()?;
        let _attached = waiter.attach(&statuses)?;
        let mut table = StatusTable::default();
        for child in &mut children {
            child.start();
        }
        if matches!(progress, Progress::Lines) {
            println!(
                "[up] domain {}: {} service(s); Ctrl-C stops",
                bus_config.domain,
                children.len()
            );
        }
        let mut last_print = Instant::now();
        loop {
            let wake = waiter.wait(Duration::from_millis(100))?;
            statuses.drain(|s| table.update(s))?;
            if wake == Wake::Stop {
                break;
            }
            let mut finished = false;
            for child in &mut children {
                finished |= child.poll();
            }
            if finished {
                break;
            }
            match &mut progress {
                Progress::Lines if last_print.elapsed() >= period => {
                    last_print = Instant::now();
                    for child in &children {
                        println!("[up] {}", table.line(child));
                    }
                }
                Progress::Lines => {}
                Progress::Callback(tick) => tick(&table),
            }
        }
        if matches!(progress, Progress::Lines) {
            println!("[up] stopping");
        }
        // In start order, which is data-flow order: each service stops after the ones that
        // feed it, and so still takes their last messages.
        let grace = Duration::from_millis(config.supervisor.stop_timeout_ms);
        for child in &mut children {
            child.request_stop();
            child.wait_stopped(grace);
        }
        statuses.drain(|s| table.update(s))?;
        match &mut progress {
            Progress::Lines => {
                for child in &children {
                    println!("[up] {}", table.line(child));
                }
            }
            Progress::Callback(tick) => tick(&table),
        }
    }
    let mut faults: Vec<Fault> = children.iter().flat_map(|c| c.faults.clone()).collect();
    faults.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    let left = Bus::close_domain(&bus_config)?;
    if left.is_empty() {
        if matches!(progress, Progress::Lines) {
            println!(
                "[up] stopped; no shared memory left in domain {}",
                bus_config.domain
            );
        }
    } else {
        let names: Vec<String> = left.iter().map(|p| p.display().to_string()).collect();
        tracing::warn!("shared memory left after shutdown: {}", names.join(", "));
    }
    Ok(Outcome {
        clean: left.is_empty(),
        faults,
    })
}
