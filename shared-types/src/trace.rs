use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

/// Pipeline stages that stamp a message on its way from sensor to motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum Stage {
    /// Driver, simulator or replay: when the sensor data was published.
    Source = 0,
    Ingest = 1,
    Lio = 2,
    Panorama = 3,
    Uncertainty = 4,
    Controller = 5,
    Motor = 6,
    Recorder = 7,
}

/// Number of [`Stage`] slots in a [`Trace`].
pub const STAGE_COUNT: usize = 8;

impl Stage {
    pub const ALL: [Stage; STAGE_COUNT] = [
        Stage::Source,
        Stage::Ingest,
        Stage::Lio,
        Stage::Panorama,
        Stage::Uncertainty,
        Stage::Controller,
        Stage::Motor,
        Stage::Recorder,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Source => "source",
            Stage::Ingest => "ingest",
            Stage::Lio => "lio",
            Stage::Panorama => "panorama",
            Stage::Uncertainty => "uncertainty",
            Stage::Controller => "controller",
            Stage::Motor => "motor",
            Stage::Recorder => "recorder",
        }
    }
}

/// Where a message came from and when each stage handled it.
///
/// `origin_time_ns` is the sensor time of the data that started the chain (for a scan, its
/// start); `seq` numbers the messages of one topic so that a subscriber sees gaps;
/// `stamps_ns[stage]` is the `CLOCK_MONOTONIC` time at which that stage published (0 = not
/// passed). End-to-end latency is read from these stamps alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct Trace {
    pub origin_time_ns: u64,
    pub seq: u64,
    pub stamps_ns: [u64; STAGE_COUNT],
}

impl Trace {
    pub fn stamp(&mut self, stage: Stage, monotonic_ns: u64) {
        self.stamps_ns[stage as usize] = monotonic_ns;
    }

    pub fn stamp_of(&self, stage: Stage) -> Option<u64> {
        match self.stamps_ns[stage as usize] {
            0 => None,
            t => Some(t),
        }
    }

    /// A trace for a message derived from `upstream`: same origin and stamps so far.
    pub fn derived(upstream: &Trace, seq: u64) -> Trace {
        Trace { seq, ..*upstream }
    }
}
