//! The kernel's PM QoS CPU latency request (`/dev/cpu_dma_latency`): while the file is
//! open with a value written to it, no CPU enters an idle state that takes longer than
//! that many microseconds to wake from. Measured here (KVM guest, haltpoll idle driver),
//! a CPU woken from a halted idle state runs the next scan's stages about a third slower;
//! holding 0 us keeps the pipeline's CPUs polling instead. It costs power: the CPUs never
//! sleep deeply while the pipeline runs.

use std::fs::{File, OpenOptions};
use std::io::Write;

const PM_QOS_CPU_LATENCY: &str = "/dev/cpu_dma_latency";

/// What became of the request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WakeLatencyState {
    /// Held at this many microseconds.
    Held(u32),
    /// Not asked for (a negative limit in the configuration).
    Off,
    /// Asked for, but the kernel file could not be opened or written (logged).
    Refused,
}

impl WakeLatencyState {
    pub fn describe(self) -> String {
        match self {
            WakeLatencyState::Held(us) => format!("CPU wake-up latency held at {us} us"),
            WakeLatencyState::Off => "CPU idle states left alone".into(),
            WakeLatencyState::Refused => "CPU wake-up latency not permitted".into(),
        }
    }
}

/// The request, held until dropped.
#[derive(Debug)]
pub struct CpuWakeLatency {
    _file: Option<File>,
    state: WakeLatencyState,
}

impl CpuWakeLatency {
    /// Holds idle CPUs to at most `max_us` microseconds of wake-up latency; a negative
    /// value asks for nothing. Where the kernel refuses (no such file, not root) it warns
    /// and returns a request that holds nothing: the pipeline runs as it would without.
    pub fn request(max_us: i64) -> Self {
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
        Self { _file: None, state }
    }

    pub fn state(&self) -> WakeLatencyState {
        self.state
    }
}
