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
    /// Asked for 0 us, but the kernel has no cpuidle driver and the stages are not on
    /// SCHED_FIFO, which polling needs: idle CPUs halt.
    Halting,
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
            WakeLatencyState::Halting => {
                "idle CPUs halt (no cpuidle driver; polled only with the stages on SCHED_FIFO)"
                    .into()
            }
            WakeLatencyState::Off => "CPU idle states left alone".into(),
            WakeLatencyState::Refused => "CPU wake-up latency not permitted".into(),
        }
    }
}

/// Whether idle cores must be polled to hold what the kernel was asked: the one decision
/// behind [`CpuWakeLatency::request`] and [`CpuWakeLatency::probe`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Polling {
    /// The kernel holds the request itself, or it was not made.
    NotNeeded,
    /// 0 us on a kernel that halts idle CPUs anyway, but the stages are not on SCHED_FIFO.
    NeedsRealtimeStages,
    Poll,
}

fn polling(kernel: WakeLatencyState, always_halts: bool, stages_realtime: bool) -> Polling {
    if kernel != WakeLatencyState::Held(0) || !always_halts {
        Polling::NotNeeded
    } else if stages_realtime {
        Polling::Poll
    } else {
        Polling::NeedsRealtimeStages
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
    ///
    /// Where the kernel would ignore 0 us (no cpuidle driver), idle pollers hold it, but
    /// only when `stages_realtime`: a SCHED_FIFO stage takes a polled core at once, while
    /// one at normal priority can wait out a poller's time slice (measured: the chain's p99
    /// rose to 9.4-12.5 ms from 6.9-8.7 ms on SCHED_FIFO, 8 scenes, docs/results/latency.md).
    pub fn request(max_us: i64, stages_realtime: bool) -> Self {
        let mut request = Self::request_from_kernel(max_us);
        match polling(request.state, kernel_always_halts(), stages_realtime) {
            Polling::NotNeeded => {}
            Polling::NeedsRealtimeStages => {
                tracing::warn!(
                    "the kernel has no cpuidle driver, so idle cores halt whatever \
                     {PM_QOS_CPU_LATENCY} asks; they are polled only while the stages run on \
                     SCHED_FIFO ([supervisor] realtime_priority > 0, where permitted)"
                );
                request.state = WakeLatencyState::Halting;
            }
            Polling::Poll => match crate::affinity::allowed_cpus() {
                Ok(cpus) => {
                    let pollers = IdlePollers::start(&cpus);
                    tracing::info!(
                        "no cpuidle driver: idle cores {:?} polled on SCHED_IDLE while the \
                         pipeline runs (threads {:?})",
                        pollers.cpus(),
                        pollers.thread_ids()
                    );
                    request.state = WakeLatencyState::Polled(pollers.cpus().len());
                    request._pollers = Some(pollers);
                }
                Err(e) => tracing::warn!("idle CPUs not polled: {e:#}"),
            },
        }
        request
    }

    /// What [`request`](Self::request) would hold here, without holding it.
    pub fn probe(max_us: i64, stages_realtime: bool) -> WakeLatencyState {
        let state = Self::request_from_kernel(max_us).state;
        match polling(state, kernel_always_halts(), stages_realtime) {
            Polling::NotNeeded => state,
            Polling::NeedsRealtimeStages => WakeLatencyState::Halting,
            Polling::Poll => crate::affinity::allowed_cpus()
                .map_or(state, |cpus| WakeLatencyState::Polled(cpus.len())),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polling_is_decided_by_the_kernel_s_answer_its_idle_driver_and_the_stages_priority() {
        use WakeLatencyState::*;
        for state in [Held(5), Off, Refused] {
            for (halts, realtime) in [(false, false), (true, false), (true, true)] {
                assert_eq!(
                    polling(state, halts, realtime),
                    Polling::NotNeeded,
                    "{state:?}"
                );
            }
        }
        assert_eq!(polling(Held(0), false, true), Polling::NotNeeded);
        assert_eq!(polling(Held(0), true, false), Polling::NeedsRealtimeStages);
        assert_eq!(polling(Held(0), true, true), Polling::Poll);
    }

    /// Pollers only for stages on SCHED_FIFO, and only where the kernel would halt anyway.
    #[test]
    fn idle_cores_are_polled_only_for_realtime_stages_on_a_halting_kernel() {
        assert_eq!(
            CpuWakeLatency::request(-1, true).state(),
            WakeLatencyState::Off
        );
        let normal = CpuWakeLatency::request(0, false);
        assert!(normal._pollers.is_none());
        let realtime = CpuWakeLatency::request(0, true);
        match (normal.state(), kernel_always_halts()) {
            (WakeLatencyState::Refused, _) => {
                assert_eq!(realtime.state(), WakeLatencyState::Refused);
            }
            (state, true) => {
                assert_eq!(state, WakeLatencyState::Halting);
                assert!(matches!(realtime.state(), WakeLatencyState::Polled(n) if n > 0));
                assert!(realtime._pollers.is_some());
            }
            (state, false) => {
                assert_eq!(state, WakeLatencyState::Held(0));
                assert_eq!(realtime.state(), WakeLatencyState::Held(0));
                assert!(realtime._pollers.is_none());
            }
        }
        assert_eq!(CpuWakeLatency::probe(0, true), realtime.state());
        assert_eq!(CpuWakeLatency::probe(0, false), normal.state());
    }
}
