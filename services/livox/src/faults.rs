//! What can be wrong with a datagram, and the count of each kind.

/// Why a datagram was skipped. Each carries the numbers that show it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PacketFault {
    #[error("datagram of {len} bytes is shorter than the 36-byte header")]
    Short { len: usize },
    #[error("protocol version {version}, expected 0")]
    WrongVersion { version: u8 },
    #[error("header says {declared} bytes, the datagram has {received}")]
    LengthMismatch { declared: u16, received: usize },
    #[error("unknown data type {data_type}")]
    UnknownDataType { data_type: u8 },
    #[error(
        "{dot_num} items of data type {data_type} need {expected} payload bytes, got {payload}"
    )]
    PointCountMismatch {
        dot_num: u16,
        data_type: u8,
        expected: usize,
        payload: usize,
    },
    #[error("{dot_num} points in one datagram, more than a packet holds ({max})")]
    TooManyPoints { dot_num: u16, max: usize },
    #[error("CRC-32 {carried:#010x} in the header, {computed:#010x} computed")]
    CrcMismatch { carried: u32, computed: u32 },
    #[error("UDP counter went back from {previous} to {got}: duplicate or reordered")]
    CounterBackwards { previous: u16, got: u16 },
    #[error("data type {data_type} arrived on the {stream} port")]
    WrongStream { data_type: u8, stream: &'static str },
}

/// The kinds of [`PacketFault`], for counting.
pub const FAULT_KINDS: [&str; 9] = [
    "short",
    "wrong-version",
    "length-mismatch",
    "unknown-data-type",
    "point-count-mismatch",
    "too-many-points",
    "crc-mismatch",
    "counter-backwards",
    "wrong-stream",
];

impl PacketFault {
    pub fn kind(&self) -> usize {
        match self {
            Self::Short { .. } => 0,
            Self::WrongVersion { .. } => 1,
            Self::LengthMismatch { .. } => 2,
            Self::UnknownDataType { .. } => 3,
            Self::PointCountMismatch { .. } => 4,
            Self::TooManyPoints { .. } => 5,
            Self::CrcMismatch { .. } => 6,
            Self::CounterBackwards { .. } => 7,
            Self::WrongStream { .. } => 8,
        }
    }

    pub fn kind_name(&self) -> &'static str {
        FAULT_KINDS[self.kind()]
    }
}

/// Skipped datagrams by kind, and packets lost on the way (gaps in the UDP counter).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FaultCounters {
    pub skipped: [u64; FAULT_KINDS.len()],
    /// Packets missing by the UDP counters of both streams.
    pub lost_packets: u64,
    /// Gaps seen (each one or more lost packets).
    pub gaps: u64,
    /// Times a counter started over far behind (the sensor restarted).
    pub counter_restarts: u64,
}

impl FaultCounters {
    /// Counts `fault` and logs it the first time its kind occurs.
    pub fn record(&mut self, stream: &str, fault: &PacketFault) {
        let count = &mut self.skipped[fault.kind()];
        *count += 1;
        if *count == 1 {
            tracing::warn!(
                "livox: {stream} datagram skipped ({}): {fault}; further ones of this kind are only counted",
                fault.kind_name()
            );
        }
    }

    pub fn record_gap(&mut self, stream: &str, expected: u16, got: u16, lost: u64) {
        self.gaps += 1;
        self.lost_packets += lost;
        if self.gaps == 1 {
            tracing::warn!(
                "livox: {lost} {stream} packets lost (UDP counter {expected} expected, {got} arrived); further gaps are only counted"
            );
        }
    }

    pub fn record_restart(&mut self, stream: &str, previous: u16, got: u16) {
        self.counter_restarts += 1;
        tracing::warn!(
            "livox: {stream} UDP counter started over ({previous} -> {got}): the sensor restarted?"
        );
    }

    pub fn skipped_total(&self) -> u64 {
        self.skipped.iter().sum()
    }

    /// "kind=count" for every kind seen, for a summary line.
    pub fn summary(&self) -> String {
        let mut parts: Vec<String> = FAULT_KINDS
            .iter()
            .zip(self.skipped)
            .filter(|(_, n)| *n > 0)
            .map(|(kind, n)| format!("{kind}={n}"))
            .collect();
        if self.lost_packets > 0 {
            parts.push(format!("lost={} in {} gaps", self.lost_packets, self.gaps));
        }
        if parts.is_empty() {
            "none".to_string()
        } else {
            parts.join(", ")
        }
    }
}
