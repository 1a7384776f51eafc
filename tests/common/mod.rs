//! Helpers of the cross-process tests: processes of the real `aeos` binary in a domain of
//! their own, and the statuses they publish.

#![allow(dead_code)]

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use aeos_bus::{Bus, BusConfig, Delivery};
use aeos_types::ServiceStatus;

pub const AEOS: &str = env!("CARGO_BIN_EXE_aeos");

/// A bus domain for one test, closed (and checked empty) at the end.
pub struct Domain {
    pub config: BusConfig,
}

impl Domain {
    pub fn new(test: &str, delivery: Delivery) -> Self {
        let config = BusConfig {
            domain: format!("it{}_{test}", std::process::id()),
            delivery,
            ..BusConfig::default()
        };
        Self { config }
    }

    /// An `aeos` command that joins this domain.
    pub fn aeos(&self, args: &[&str]) -> Command {
        let mut command = Command::new(AEOS);
        command
            .args(args)
            .envs(self.config.to_env())
            .env("RUST_LOG", "info,iceoryx2=warn")
            .stdin(Stdio::null());
        command
    }

    pub fn spawn(&self, args: &[&str]) -> Proc {
        Proc::spawn(self.aeos(args), args)
    }

    pub fn bus(&self, name: &str) -> Bus {
        Bus::open(self.config.clone(), name).expect("join the test domain")
    }
}

impl Drop for Domain {
    fn drop(&mut self) {
        let _ = Bus::close_domain(&self.config);
    }
}

/// A child process whose stdout and stderr are collected line by line.
pub struct Proc {
    pub name: String,
    child: Option<Child>,
    pub stdout: Arc<Mutex<Vec<String>>>,
    pub stderr: Arc<Mutex<Vec<String>>>,
    status: Option<ExitStatus>,
}

impl Proc {
    pub fn spawn(mut command: Command, args: &[&str]) -> Self {
        command.stdout(Stdio::piped()).stderr(Stdio::piped());
        let mut child = command.spawn().expect("spawn aeos");
        let stdout = Arc::new(Mutex::new(Vec::new()));
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let name = args.join(" ");
        collect(
            child.stdout.take().expect("piped stdout"),
            stdout.clone(),
            None,
        );
        collect(
            child.stderr.take().expect("piped stderr"),
            stderr.clone(),
            Some(name.clone()),
        );
        Self {
            name,
            child: Some(child),
            stdout,
            stderr,
            status: None,
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(Child::id).unwrap_or(0)
    }

    /// Whether the process is still running (it has not exited, on its own or by a signal).
    pub fn is_running(&mut self) -> bool {
        match self.child.as_mut() {
            Some(child) => matches!(child.try_wait(), Ok(None)),
            None => false,
        }
    }

    pub fn signal(&self, signal: i32) {
        if let Some(child) = &self.child {
            // SAFETY: kill(2) with a pid and a signal number; no memory is involved.
            unsafe {
                libc::kill(child.id() as libc::pid_t, signal);
            }
        }
    }

    /// Waits for the exit; panics (after killing it) when it takes longer than `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        if let Some(status) = self.status {
            return status;
        }
        let mut child = self.child.take().expect("process");
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = child.try_wait().expect("try_wait") {
                // Let the reader threads take the last lines.
                std::thread::sleep(Duration::from_millis(50));
                self.status = Some(status);
                return status;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "`aeos {}` did not exit within {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                    self.name,
                    self.stdout_text(),
                    self.stderr_text()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn stdout_text(&self) -> String {
        self.stdout.lock().map(|l| l.join("\n")).unwrap_or_default()
    }

    pub fn stderr_text(&self) -> String {
        self.stderr.lock().map(|l| l.join("\n")).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn collect(
    stream: impl std::io::Read + Send + 'static,
    lines: Arc<Mutex<Vec<String>>>,
    echo: Option<String>,
) {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            if let Some(name) = &echo {
                eprintln!("[{name}] {line}");
            }
            if let Ok(mut lines) = lines.lock() {
                lines.push(line);
            }
        }
    });
}

/// Runs `aeos args` to the end and returns (exit code, stdout, stderr).
pub fn run_aeos(domain: &Domain, args: &[&str], timeout: Duration) -> (i32, String, String) {
    let mut proc = domain.spawn(args);
    let status = proc.wait(timeout);
    (
        status.code().unwrap_or(-1),
        proc.stdout_text(),
        proc.stderr_text(),
    )
}

/// The newest `aeos/status` of each service in a domain, read by a node of the test's own.
pub struct StatusWatch {
    bus: Bus,
    subscriber: aeos_bus::Subscriber<ServiceStatus>,
    latest: HashMap<String, ServiceStatus>,
}

impl StatusWatch {
    pub fn new(domain: &Domain) -> Self {
        let bus = domain.bus("test_status_watch");
        let subscriber = bus
            .subscriber::<ServiceStatus>()
            .expect("status subscriber");
        Self {
            bus,
            subscriber,
            latest: HashMap::new(),
        }
    }

    pub fn poll(&mut self) -> &HashMap<String, ServiceStatus> {
        let latest = &mut self.latest;
        self.subscriber
            .drain(|s| {
                latest.insert(s.name.as_str().to_string(), *s);
            })
            .expect("read statuses");
        &self.latest
    }

    /// Waits until `service` reports `messages_in >= count` and then stays there for a
    /// status period; returns the final count. Panics with what it saw after `timeout`.
    pub fn wait_for_input(&mut self, service: &str, count: u64, timeout: Duration) -> u64 {
        let deadline = Instant::now() + timeout;
        loop {
            let seen = self.poll().get(service).map(|s| s.messages_in).unwrap_or(0);
            if seen >= count {
                return seen;
            }
            assert!(
                Instant::now() < deadline,
                "{service} received {seen} of {count} messages within {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Waits until two successive statuses of `service` report the same `messages_in` (its
    /// input has stopped arriving); returns that count. Panics with what it saw after
    /// `timeout`.
    pub fn wait_until_settled(&mut self, service: &str, timeout: Duration) -> u64 {
        let deadline = Instant::now() + timeout;
        let mut last: Option<(u64, u64)> = None; // (status time, messages_in)
        loop {
            if let Some(s) = self.poll().get(service) {
                let (time, seen) = (s.trace.origin_time_ns, s.messages_in);
                match last {
                    Some((t, n)) if time > t && seen == n => return seen,
                    Some((t, _)) if time <= t => {}
                    _ => last = Some((time, seen)),
                }
            }
            assert!(
                Instant::now() < deadline,
                "{service}'s input did not settle within {timeout:?} (last status: {last:?})"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn bus(&self) -> &Bus {
        &self.bus
    }
}

/// Waits until `predicate` holds, polling every 50 ms; panics with `what` after `timeout`.
pub fn wait_until(what: &str, timeout: Duration, predicate: impl FnMut() -> bool) {
    aeos_testkit::wait_until(what, timeout, Duration::from_millis(50), predicate);
}

pub fn temp_dir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("aeos-it-")
        .tempdir()
        .expect("temp dir")
}

pub fn path_str(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

pub fn file_in(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

/// An `aeos up` configuration in `dir` that supervises ingest alone, with a status line
/// every 0.2 s.
#[allow(dead_code)]
pub fn ingest_only_up_config(dir: &tempfile::TempDir) -> PathBuf {
    let config = file_in(dir, "onboard.toml");
    std::fs::write(
        &config,
        "[supervisor]\nstatus_period_s = 0.2\n\n[[services]]\nname = \"ingest\"\n",
    )
    .expect("write config");
    config
}

/// Replays `generated` at full speed through an ingest process into a recorder of `topics`,
/// then stops ingest (which releases its last, partial scan) and the recorder. `expected`
/// are the recorder's message counts before and after ingest's stop. Returns the recorder's
/// stdout and the replay's.
pub fn replay_through_ingest_into_recorder(
    domain: &Domain,
    generated: &Path,
    recorded: &Path,
    topics: &str,
    wait_subscribers: usize,
    expected: (u64, u64),
) -> (String, String) {
    let t = Duration::from_secs(60);
    let mut status = StatusWatch::new(domain);
    let mut ingest = domain.spawn(&["service", "ingest"]);
    let mut recorder = domain.spawn(&["record", "--out", path_str(recorded), "--topics", topics]);
    let wait = wait_subscribers.to_string();
    let (code, replay_out, stderr) = run_aeos(
        domain,
        &[
            "replay",
            path_str(generated),
            "--max",
            "--wait-subscribers",
            &wait,
            "--topics",
            "sensor/lidar,sensor/imu,sensor/encoder",
        ],
        t,
    );
    assert_eq!(code, 0, "replay failed:\n{replay_out}\n{stderr}");
    status.wait_for_input("record", expected.0, t);
    ingest.signal(libc::SIGTERM);
    assert!(ingest.wait(t).success(), "{}", ingest.stderr_text());
    status.wait_for_input("record", expected.1, t);
    recorder.signal(libc::SIGINT);
    assert!(recorder.wait(t).success(), "{}", recorder.stderr_text());
    (recorder.stdout_text(), replay_out)
}

/// `aeos sim record` of the first `seconds` of the building flight into `out`.
pub fn record_building_flight(domain: &Domain, seconds: u32, out: &Path) {
    let seconds = seconds.to_string();
    let (code, stdout, stderr) = run_aeos(
        domain,
        &[
            "sim",
            "record",
            "--scene",
            "building",
            "--duration",
            &seconds,
            "--out",
            path_str(out),
        ],
        Duration::from_secs(300),
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
}
