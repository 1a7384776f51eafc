//! The serial port: opening it (baud rate, short read timeout, DTR raised, as STM32 USB CDC
//! firmware expects), and a supervisor that reopens it with exponential backoff when it
//! disappears. Every error names the port.

use std::io::{self, Read, Write};
use std::time::Duration;

/// A byte stream the link can run over (a serial port, one end of a pty pair).
pub trait Port: Read + Write + Send {}
impl<T: Read + Write + Send + ?Sized> Port for T {}

/// Why the port could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    #[error("serial port {path}: cannot open: {source}")]
    Open {
        path: String,
        #[source]
        source: serialport::Error,
    },
    #[error("serial port {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: io::Error,
    },
    #[error("serial port {path}: closed by the other end")]
    Closed { path: String },
}

/// Opens `path` at `baud`, raw 8N1 without flow control, with `read_timeout` (reads return
/// what arrived, or time out after it).
pub fn open_port(
    path: &str,
    baud: u32,
    read_timeout: Duration,
) -> Result<Box<dyn serialport::SerialPort>, SerialError> {
    port_settings(path, baud, read_timeout)
        .open()
        .map_err(|source| SerialError::Open {
            path: path.to_string(),
            source,
        })
}

/// 8N1, no flow control, DTR up (a USB CDC device may wait for it).
fn port_settings(path: &str, baud: u32, read_timeout: Duration) -> serialport::SerialPortBuilder {
    serialport::new(path, baud)
        .timeout(read_timeout)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .dtr_on_open(true)
}

/// [`open_port`] as the platform's own type, whose descriptor a caller can wait on.
#[cfg(unix)]
pub fn open_native_port(
    path: &str,
    baud: u32,
    read_timeout: Duration,
) -> Result<serialport::TTYPort, SerialError> {
    port_settings(path, baud, read_timeout)
        .open_native()
        .map_err(|source| SerialError::Open {
            path: path.to_string(),
            source,
        })
}

/// Exponential backoff between reopening attempts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    min_ns: u64,
    max_ns: u64,
    current_ns: u64,
    next_ns: u64,
}

impl Backoff {
    pub fn new(min: Duration, max: Duration) -> Self {
        let min_ns = min.as_nanos().max(1) as u64;
        let max_ns = (max.as_nanos() as u64).max(min_ns);
        Self {
            min_ns,
            max_ns,
            current_ns: min_ns,
            next_ns: 0,
        }
    }

    /// Whether an attempt may be made at `now_ns`.
    pub fn ready(&self, now_ns: u64) -> bool {
        now_ns >= self.next_ns
    }

    /// Nanoseconds until the next attempt.
    pub fn wait_ns(&self, now_ns: u64) -> u64 {
        self.next_ns.saturating_sub(now_ns)
    }

    /// An attempt failed at `now_ns`: the next waits the current delay, which doubles.
    pub fn failed(&mut self, now_ns: u64) -> u64 {
        let delay = self.current_ns;
        self.next_ns = now_ns + delay;
        self.current_ns = (self.current_ns * 2).min(self.max_ns);
        delay
    }

    /// The port was lost at `now_ns` after working: retry after the shortest delay.
    pub fn lost(&mut self, now_ns: u64) {
        self.current_ns = self.min_ns;
        self.next_ns = now_ns + self.min_ns;
    }

    /// An attempt worked: the next loss starts from the shortest delay.
    pub fn succeeded(&mut self) {
        self.current_ns = self.min_ns;
    }
}

/// What [`PortSupervisor::ensure_open`] did.
#[derive(Debug, PartialEq, Eq)]
pub enum OpenOutcome {
    AlreadyOpen,
    Opened,
    /// Not open; the next attempt is due in this many ns.
    Waiting(u64),
}

/// Owns the port and reopens it when it is lost. The opener is any function that makes a
/// [`Port`]: [`open_port`] on a device path in the service, a pty in tests.
pub struct PortSupervisor<F> {
    path: String,
    opener: F,
    port: Option<Box<dyn Port>>,
    backoff: Backoff,
    open_failures: u64,
    opens: u64,
    failure_logged: bool,
}

impl<F> PortSupervisor<F>
where
    F: FnMut() -> Result<Box<dyn Port>, SerialError>,
{
    /// `path` names the port in logs and errors.
    pub fn new(path: impl Into<String>, opener: F, backoff: Backoff) -> Self {
        Self {
            path: path.into(),
            opener,
            port: None,
            backoff,
            open_failures: 0,
            opens: 0,
            failure_logged: false,
        }
    }

    pub fn path(&self) -> &str {
        &self.path
    }

    pub fn is_open(&self) -> bool {
        self.port.is_some()
    }

    /// Failed attempts to open, and successful opens.
    pub fn open_stats(&self) -> (u64, u64) {
        (self.open_failures, self.opens)
    }

    /// Opens the port if it is closed and the backoff allows.
    pub fn ensure_open(&mut self, now_ns: u64) -> OpenOutcome {
        if self.port.is_some() {
            return OpenOutcome::AlreadyOpen;
        }
        if !self.backoff.ready(now_ns) {
            return OpenOutcome::Waiting(self.backoff.wait_ns(now_ns));
        }
        match (self.opener)() {
            Ok(port) => {
                self.port = Some(port);
                self.opens += 1;
                self.backoff.succeeded();
                self.failure_logged = false;
                tracing::info!(path = %self.path, "rotor: serial port open");
                OpenOutcome::Opened
            }
            Err(e) => {
                self.open_failures += 1;
                let delay = self.backoff.failed(now_ns);
                if !self.failure_logged {
                    self.failure_logged = true;
                    tracing::warn!(
                        "rotor: {e}; retrying with backoff (first retry in {} ms)",
                        delay / 1_000_000
                    );
                } else {
                    tracing::debug!(failures = self.open_failures, "rotor: {e}");
                }
                OpenOutcome::Waiting(delay)
            }
        }
    }

    /// Reads what arrived (0 on a timeout or when closed). On an error or end of file the
    /// port is dropped and the error returned; the next [`Self::ensure_open`] reopens it.
    pub fn read(&mut self, buf: &mut [u8], now_ns: u64) -> Result<usize, SerialError> {
        let Some(port) = &mut self.port else {
            return Ok(0);
        };
        match port.read(buf) {
            Ok(0) => Err(self.lose(now_ns, None)),
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut
                        | io::ErrorKind::WouldBlock
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(self.lose(now_ns, Some(e))),
        }
    }

    /// Writes all of `bytes`; on an error the port is dropped.
    pub fn write_all(&mut self, bytes: &[u8], now_ns: u64) -> Result<(), SerialError> {
        let Some(port) = &mut self.port else {
            return Ok(());
        };
        match port.write_all(bytes).and_then(|()| port.flush()) {
            Ok(()) => Ok(()),
            Err(e) => Err(self.lose(now_ns, Some(e))),
        }
    }

    fn lose(&mut self, now_ns: u64, e: Option<io::Error>) -> SerialError {
        self.port = None;
        self.backoff.lost(now_ns);
        let path = self.path.clone();
        match e {
            Some(source) => SerialError::Io { path, source },
            None => SerialError::Closed { path },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_up_to_its_limit_and_restarts_after_a_loss() {
        let ms = 1_000_000;
        let mut b = Backoff::new(Duration::from_millis(100), Duration::from_millis(450));
        assert!(b.ready(0));
        assert_eq!(b.failed(0), 100 * ms);
        assert!(!b.ready(99 * ms) && b.ready(100 * ms));
        assert_eq!(b.failed(100 * ms), 200 * ms);
        assert_eq!(b.failed(300 * ms), 400 * ms);
        assert_eq!(b.failed(700 * ms), 450 * ms);
        assert_eq!(b.wait_ns(1_000 * ms), 150 * ms);
        b.succeeded();
        b.lost(2_000 * ms);
        assert_eq!(b.wait_ns(2_000 * ms), 100 * ms);
    }

    #[test]
    fn a_missing_device_is_an_error_naming_it() {
        let e = open_port("/dev/aeos-no-such-port", 921_600, Duration::from_millis(1))
            .err()
            .unwrap();
        assert!(e.to_string().contains("/dev/aeos-no-such-port"), "{e}");
        let mut s = PortSupervisor::new(
            "/dev/aeos-no-such-port",
            || {
                open_port("/dev/aeos-no-such-port", 9_600, Duration::from_millis(1))
                    .map(|p| Box::new(p) as Box<dyn Port>)
            },
            Backoff::new(Duration::from_millis(10), Duration::from_millis(40)),
        );
        assert_eq!(s.ensure_open(0), OpenOutcome::Waiting(10_000_000));
        assert_eq!(s.ensure_open(5_000_000), OpenOutcome::Waiting(5_000_000));
        assert_eq!(s.ensure_open(10_000_000), OpenOutcome::Waiting(20_000_000));
        assert_eq!(s.open_stats(), (2, 0));
        let mut buf = [0u8; 8];
        assert_eq!(s.read(&mut buf, 0).unwrap(), 0);
    }
}
