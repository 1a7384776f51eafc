use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use aeos_bus::BusConfig;

use crate::onboard_config::{ServiceEntry, SupervisorConfig};

/// A service that ended when it was not told to: when (s since the supervisor started),
/// how, and how long until it ran again.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Fault {
    pub service: String,
    pub at_s: f64,
    pub exit: String,
    pub restarted_after_s: Option<f64>,
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {} at {:.1} s", self.service, self.exit, self.at_s)?;
        match self.restarted_after_s {
            Some(after) => write!(f, ", running again {after:.2} s later"),
            None => write!(f, ", not running again"),
        }
    }
}

/// One supervised process and its restart state.
pub struct SupervisedChild {
    pub name: String,
    program: PathBuf,
    args: Vec<String>,
    env: Vec<(&'static str, String)>,
    process: Option<Child>,
    started: Instant,
    pub restarts: u32,
    crashes_in_a_row: u32,
    restart_at: Option<Instant>,
    pub last_exit: Option<String>,
    pub faults: Vec<Fault>,
    exited_at: Option<Instant>,
    supervisor_started: Instant,
    finishes_run: bool,
    backoff_initial: Duration,
    backoff_max: Duration,
    stable_after: Duration,
    /// SCHED_FIFO priority the process starts with, if any.
    realtime_priority: Option<i32>,
}

/// The services that run on SCHED_FIFO when `[supervisor] realtime_priority` is set: the
/// stages and the hardware drivers, not the simulator, replay or recorder that feed and
/// watch them.
pub const REALTIME_SERVICES: [&str; 8] = [
    "ingest",
    "lio",
    "panorama",
    "uncertainty",
    "controller",
    "livox",
    "rotor",
    "mavlink",
];

impl SupervisedChild {
    pub fn new(
        entry: &ServiceEntry,
        config_path: Option<&Path>,
        program: &Path,
        bus: &BusConfig,
        supervisor: &SupervisorConfig,
        realtime_permitted: bool,
    ) -> Self {
        let args = entry.args.clone().unwrap_or_else(|| {
            let mut args = vec!["service".to_string(), entry.name.clone()];
            if let Some(path) = config_path {
                args.push("--config".to_string());
                args.push(path.display().to_string());
            }
            args
        });
        Self {
            name: entry.name.clone(),
            program: program.to_path_buf(),
            args,
            env: bus.to_env(),
            process: None,
            started: Instant::now(),
            restarts: 0,
            crashes_in_a_row: 0,
            restart_at: None,
            last_exit: None,
            faults: Vec::new(),
            exited_at: None,
            supervisor_started: Instant::now(),
            finishes_run: entry.finishes_run,
            backoff_initial: Duration::from_millis(supervisor.restart_backoff_initial_ms),
            backoff_max: Duration::from_millis(supervisor.restart_backoff_max_ms),
            stable_after: Duration::from_secs_f64(supervisor.stable_after_s.max(0.0)),
            realtime_priority: (realtime_permitted
                && supervisor.realtime_priority > 0
                && REALTIME_SERVICES.contains(&entry.name.as_str()))
            .then_some(i32::from(supervisor.realtime_priority)),
        }
    }

    pub fn pid(&self) -> Option<u32> {
        self.process.as_ref().map(Child::id)
    }

    pub fn start(&mut self) {
        let mut command = Command::new(&self.program);
        command
            .args(&self.args)
            .envs(self.env.iter().map(|(k, v)| (*k, v.as_str())))
            .stdin(Stdio::null())
            // Its own process group: a Ctrl-C reaches only the supervisor, which stops the
            // services in order, upstream first, so that nothing in flight is lost.
            .process_group(0);
        let realtime = self.realtime_priority;
        // SAFETY: prctl and sched_setscheduler are async-signal-safe. The first makes the
        // child end when the supervisor dies, so that no service outlives it; the second
        // puts it on SCHED_FIFO (its threads inherit it), which the supervisor found
        // permitted before it started anything.
        unsafe {
            command.pre_exec(move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                if let Some(priority) = realtime {
                    let param = libc::sched_param {
                        sched_priority: priority,
                    };
                    libc::sched_setscheduler(0, libc::SCHED_FIFO, &param);
                }
                Ok(())
            });
        }
        let spawned = command.spawn();
        match spawned {
            Ok(child) => {
                match self.realtime_priority {
                    Some(p) => {
                        tracing::info!("{}: started, pid {}, SCHED_FIFO {p}", self.name, child.id())
                    }
                    None => tracing::info!("{}: started, pid {}", self.name, child.id()),
                }
                if let (Some(exited), Some(fault)) = (self.exited_at.take(), self.faults.last_mut())
                {
                    fault.restarted_after_s = Some(exited.elapsed().as_secs_f64());
                }
                self.process = Some(child);
                self.started = Instant::now();
                self.restart_at = None;
            }
            Err(e) => {
                tracing::error!(
                    "{}: cannot start {} {:?}: {e}",
                    self.name,
                    self.program.display(),
                    self.args
                );
                self.schedule_restart();
            }
        }
    }

    /// Notices an exit and restarts when the backoff has passed. Returns true when this
    /// service finished its work (exit code 0 and `finishes_run`): the run is over.
    pub fn poll(&mut self) -> bool {
        if let Some(child) = &mut self.process {
            match child.try_wait() {
                Ok(None) => return false,
                Ok(Some(status)) if status.success() && self.finishes_run => {
                    tracing::info!("{}: finished; ending the run", self.name);
                    self.last_exit = Some(describe_exit(status));
                    self.process = None;
                    return true;
                }
                Ok(Some(status)) => {
                    let how = describe_exit(status);
                    tracing::warn!(
                        "{}: exited ({how}) after {:.1} s",
                        self.name,
                        self.started.elapsed().as_secs_f64()
                    );
                    self.faults.push(Fault {
                        service: self.name.clone(),
                        at_s: self.supervisor_started.elapsed().as_secs_f64(),
                        exit: format!("exited ({how})"),
                        restarted_after_s: None,
                    });
                    self.exited_at.get_or_insert_with(Instant::now);
                    self.last_exit = Some(how);
                    self.process = None;
                    self.schedule_restart();
                }
                Err(e) => {
                    tracing::warn!("{}: cannot query the process: {e}", self.name);
                    return false;
                }
            }
        }
        if let Some(at) = self.restart_at {
            if Instant::now() >= at {
                self.restarts += 1;
                self.start();
            }
        }
        false
    }

    fn schedule_restart(&mut self) {
        if self.started.elapsed() >= self.stable_after {
            self.crashes_in_a_row = 0;
        }
        let factor = 1u32 << self.crashes_in_a_row.min(16);
        let delay = (self.backoff_initial * factor).min(self.backoff_max);
        self.crashes_in_a_row += 1;
        tracing::info!("{}: restarting in {} ms", self.name, delay.as_millis());
        self.restart_at = Some(Instant::now() + delay);
    }

    pub fn request_stop(&mut self) {
        self.restart_at = None;
        if let Some(child) = &self.process {
            // SAFETY: kill with a pid we spawned and have not reaped yet.
            unsafe {
                libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }

    /// Waits for the process to end, killing it after `grace`.
    pub fn wait_stopped(&mut self, grace: Duration) {
        let Some(mut child) = self.process.take() else {
            return;
        };
        let deadline = Instant::now() + grace;
        loop {
            match child.try_wait() {
                Ok(Some(status)) => {
                    self.last_exit = Some(describe_exit(status));
                    return;
                }
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(20))
                }
                _ => {
                    tracing::warn!("{}: did not stop within {grace:?}; killing it", self.name);
                    let _ = child.kill();
                    let _ = child.wait();
                    self.last_exit = Some("killed at shutdown".to_string());
                    return;
                }
            }
        }
    }
}

fn describe_exit(status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit code {code}"),
        (None, Some(signal)) => format!("signal {signal}"),
        _ => "unknown".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn child(name: &str, priority: u8, permitted: bool) -> SupervisedChild {
        let entry = ServiceEntry {
            name: name.to_string(),
            args: Some(vec!["30".to_string()]),
            finishes_run: false,
        };
        let supervisor = SupervisorConfig {
            realtime_priority: priority,
            ..SupervisorConfig::default()
        };
        SupervisedChild::new(
            &entry,
            None,
            Path::new("/bin/sleep"),
            &BusConfig::default(),
            &supervisor,
            permitted,
        )
    }

    fn policy_of(child: &SupervisedChild) -> i32 {
        let pid = child.pid().expect("started") as libc::pid_t;
        // SAFETY: a query of a child process that is alive until the test kills it.
        unsafe { libc::sched_getscheduler(pid) }
    }

    #[test]
    fn a_stage_starts_on_sched_fifo_and_the_recorder_does_not() {
        if crate::supervisor::realtime::fifo_permitted(50).is_err() {
            eprintln!("skipped: SCHED_FIFO is not permitted here");
            return;
        }
        let mut stage = child("lio", 50, true);
        let mut recorder = child("record", 50, true);
        let mut normal = child("lio", 0, true);
        for c in [&mut stage, &mut recorder, &mut normal] {
            c.start();
        }
        let policies = [&stage, &recorder, &normal].map(policy_of);
        for c in [&mut stage, &mut recorder, &mut normal] {
            c.request_stop();
            c.wait_stopped(Duration::from_secs(2));
        }
        assert_eq!(policies[0], libc::SCHED_FIFO, "the stage");
        assert_eq!(policies[1], libc::SCHED_OTHER, "the recorder");
        assert_eq!(policies[2], libc::SCHED_OTHER, "realtime_priority = 0");
    }

    #[test]
    fn where_fifo_is_not_permitted_a_stage_starts_at_normal_priority() {
        let mut stage = child("lio", 50, false);
        stage.start();
        let policy = policy_of(&stage);
        stage.request_stop();
        stage.wait_stopped(Duration::from_secs(2));
        assert_eq!(policy, libc::SCHED_OTHER);
    }
}
