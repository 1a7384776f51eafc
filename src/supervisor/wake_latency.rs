//! The kernel's PM QoS CPU latency request (`/dev/cpu_dma_latency`): while the file is
//! open with a value written to it, no CPU enters an idle state that takes longer than
//! that many microseconds to wake from. Measured here (KVM guest, haltpoll idle driver),
//! a CPU woken from a halted idle state runs the next scan's stages about a third slower;
//! holding 0 us keeps the pipeline's CPUs polling instead. It costs power: the CPUs never
//! sleep deeply while the pipeline runs. A kernel without a cpuidle driver ignores the
//! request; there 0 us is held by [`IdlePollers`] instead.

use std::fs::{File, OpenOptions};
use std::io::Write;

use super::idle_poll::{kernel_always_halts, IdlePollers};

const PM_QOS_CPU_LATENCY: &str = "/dev/cpu_dma_latency";

/// What became of the request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WakeLatencyState {
    /// Held at this many microseconds.
    Held(u32),
    /// Held at 0 us by a SCHED_IDLE poller on each of this many cores: the kernel has no
    /// cpuidle driver and would halt idle CPUs whatever the request.
    Polled(usize),
    /// Not asked for (a negative limit in the configuration).
    Off,
    /// Asked for, but the kernel file could not be opened or written (logged).
    Refused,
}

impl WakeLatencyState {
    pub fn describe(self) -> String {
        match self {
            WakeLatencyState::Held(us) => format!("CPU wake-up latency held at {us} us"),
            WakeLatencyState::Polled(cores) => format!(
                "CPU wake-up latency held at 0 us by polling on {cores} core(s) (the kernel \
                 has no cpuidle driver)"
            ),
            WakeLatencyState::Off => "CPU idle states left alone".into(),
            WakeLatencyState::Refused => "CPU wake-up latency not permitted".into(),
        }
    }
}

/// The request, held until dropped.
#[derive(Debug)]
pub struct CpuWakeLatency {
    _file: Option<File>,
    _pollers: Option<IdlePollers>,
    state: WakeLatencyState,
}

impl CpuWakeLatency {
    /// Holds idle CPUs to at most `max_us` microseconds of wake-up latency; a negative
    /// value asks for nothing. Where the kernel refuses (no such file, not root) it warns
    /// and returns a request that holds nothing: the pipeline runs as it would without.
    /// Where the kernel would ignore 0 us (no cpuidle driver), idle pollers hold it.
    pub fn request(max_us: i64) -> Self {
        let mut request = Self::request_from_kernel(max_us);
        if request.state == WakeLatencyState::Held(0) && kernel_always_halts() {
            match crate::affinity::allowed_cpus() {
                Ok(cpus) => {
                    let pollers = IdlePollers::start(&cpus);
                    tracing::info!(
                        "no cpuidle driver: idle cores {:?} polled on SCHED_IDLE while the \
                         pipeline runs",
                        pollers.cpus()
                    );
                    request.state = WakeLatencyState::Polled(pollers.cpus().len());
                    request._pollers = Some(pollers);
                }
                Err(e) => tracing::warn!("idle CPUs not polled: {e:#}"),
            }
        }
        request
    }

    /// What [`request`](Self::request) would hold here, without holding it.
    pub fn probe(max_us: i64) -> WakeLatencyState {
        match Self::request_from_kernel(max_us).state {
            WakeLatencyState::Held(0) if kernel_always_halts() => crate::affinity::allowed_cpus()
                .map_or(WakeLatencyState::Held(0), |cpus| {
                    WakeLatencyState::Polled(cpus.len())
                }),
            state => state,
        }
    }

    fn request_from_kernel(max_us: i64) -> Self {
        let Ok(max_us) = u32::try_from(max_us) else {
            return Self::none(WakeLatencyState::Off);
        };
        let held = OpenOptions::new()
            .write(true)
            .open(PM_QOS_CPU_LATENCY)
            .and_then(|mut file| {
                // The kernel takes the value as a native-endian 32-bit integer.
                file.write_all(&max_us.to_ne_bytes())?;
                Ok(file)
            });
        match held {
            Ok(file) => {
                tracing::info!(
                    "holding {PM_QOS_CPU_LATENCY} at {max_us} us while the pipeline runs"
                );
                Self {
                    _file: Some(file),
                    _pollers: None,
                    state: WakeLatencyState::Held(max_us),
                }
            }
            Err(e) => {
                tracing::warn!(
                    "cannot hold {PM_QOS_CPU_LATENCY} at {max_us} us ({e}): idle CPUs may \
                     wake slowly and the latency will be higher"
                );
                Self::none(WakeLatencyState::Refused)
            }
        }
    }

    fn none(state: WakeLatencyState) -> Self {
        Self {
            _file: None,
            _pollers: None,
            state,
        }
    }

    pub fn state(&self) -> WakeLatencyState {
        self.state
    }
}
