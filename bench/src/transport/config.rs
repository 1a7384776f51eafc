//! What one run of the benchmark measures: its settings, the wake modes and the transports.

use std::fmt;
use std::time::Duration;

use aeos_types::SCAN_MAX_POINTS;
use clap::builder::PossibleValue;

use super::BenchError;

/// Largest `warmup + messages`: the sequence tag in the points is an `f32`, exact up to 2^24.
const MAX_TOTAL_MESSAGES: usize = 1 << 24;

/// Settings of one run of [`run_hop_bench`].
#[derive(Debug, Clone)]
pub struct HopBenchConfig {
    /// Messages measured per transport.
    pub messages: usize,
    /// Messages sent (and checked) before those, not measured.
    pub warmup: usize,
    /// Time between two sends (absolute deadlines): long enough that every hop finds empty
    /// queues.
    pub period: Duration,
    /// Points written into every scan (at most `SCAN_MAX_POINTS`); the whole struct is sent
    /// either way.
    pub points: usize,
    /// Wake modes measured, in this order, each with both transports and the same messages.
    pub wake: Vec<WakeMode>,
}

impl Default for HopBenchConfig {
    /// 2,000 messages after 100 warm-up ones, one every 2 ms, 24,000 points each; event then
    /// poll.
    fn default() -> Self {
        Self {
            messages: 2_000,
            warmup: 100,
            period: Duration::from_millis(2),
            points: SCAN_MAX_POINTS,
            wake: WakeMode::ALL.to_vec(),
        }
    }
}

/// How the receiving peer learns that a message has come.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WakeMode {
    /// It sleeps until woken (iceoryx2 event listener; blocking socket read).
    Event,
    /// It spins on a non-blocking receive and keeps one core busy.
    Poll,
}

impl WakeMode {
    pub const ALL: [WakeMode; 2] = [WakeMode::Event, WakeMode::Poll];

    /// The name in arguments and reports: `event` or `poll`.
    pub fn arg(self) -> &'static str {
        match self {
            WakeMode::Event => "event",
            WakeMode::Poll => "poll",
        }
    }

    /// `event`, `poll` or `both` (event then poll).
    pub fn parse_selection(arg: &str) -> Result<Vec<WakeMode>, BenchError> {
        match arg {
            "both" => Ok(WakeMode::ALL.to_vec()),
            _ => WakeMode::ALL
                .into_iter()
                .find(|w| w.arg() == arg)
                .map(|w| vec![w])
                .ok_or_else(|| {
                    BenchError::Config(format!(
                        "unknown wake mode {arg:?} (expected event | poll | both)"
                    ))
                }),
        }
    }
}

impl fmt::Display for WakeMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.arg())
    }
}

/// The two ways a message crosses from publisher to subscriber.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// `aeos-bus`: iceoryx2 shared memory, event wake-up.
    ZeroCopy,
    /// A Unix domain stream socket: the bytes are copied in and out of the kernel.
    Socket,
}

impl Transport {
    /// The name in peer arguments.
    pub(super) fn arg(self) -> &'static str {
        match self {
            Transport::ZeroCopy => "zero-copy",
            Transport::Socket => "socket",
        }
    }

    /// The name in reports.
    pub fn label(self) -> &'static str {
        match self {
            Transport::ZeroCopy => "zero-copy (aeos-bus, iceoryx2)",
            Transport::Socket => "copy (Unix socket)",
        }
    }
}

impl fmt::Display for Transport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

impl HopBenchConfig {
    /// An error naming the first setting that the benchmark cannot run with.
    pub(super) fn check(&self) -> Result<(), BenchError> {
        if self.messages == 0 {
            return Err(BenchError::Config("messages must be at least 1".into()));
        }
        if self.points == 0 || self.points > SCAN_MAX_POINTS {
            return Err(BenchError::Config(format!(
                "points must be 1..={SCAN_MAX_POINTS}, not {}",
                self.points
            )));
        }
        if self.period.is_zero() {
            return Err(BenchError::Config("period must be positive".into()));
        }
        if self.messages.saturating_add(self.warmup) > MAX_TOTAL_MESSAGES {
            return Err(BenchError::Config(format!(
                "messages + warmup must be at most {MAX_TOTAL_MESSAGES}"
            )));
        }
        if self.wake.is_empty() {
            return Err(BenchError::Config(
                "at least one wake mode is needed".into(),
            ));
        }
        if WakeMode::ALL
            .iter()
            .any(|w| self.wake.iter().filter(|c| *c == w).count() > 1)
        {
            return Err(BenchError::Config(format!(
                "wake modes {:?} name one twice",
                self.wake
            )));
        }
        Ok(())
    }
}

/// The names of [`WakeMode::arg`], for the peer's arguments.
impl clap::ValueEnum for WakeMode {
    fn value_variants<'a>() -> &'a [Self] {
        &WakeMode::ALL
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.arg()))
    }
}

/// The names of [`Transport::arg`], for the peer's arguments.
impl clap::ValueEnum for Transport {
    fn value_variants<'a>() -> &'a [Self] {
        &[Transport::ZeroCopy, Transport::Socket]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.arg()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wake_selections_parse_and_unknown_ones_are_named() {
        assert_eq!(
            WakeMode::parse_selection("both").expect("both"),
            vec![WakeMode::Event, WakeMode::Poll]
        );
        assert_eq!(
            WakeMode::parse_selection("poll").expect("poll"),
            vec![WakeMode::Poll]
        );
        let err = WakeMode::parse_selection("yell").expect_err("refused");
        assert!(err.to_string().contains("yell"), "{err}");
    }
}
