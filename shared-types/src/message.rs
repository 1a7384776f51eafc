//! The topic of each message type, and dispatch from a topic name to its type.

use core::fmt::Debug;
use core::mem::{offset_of, size_of};

use bytemuck::Pod;
use iceoryx2::prelude::ZeroCopySend;

use crate::*;

/// A wire message: one type per topic, with a [`Trace`] as its first field.
pub trait Message: Pod + ZeroCopySend + Debug + Send + 'static {
    /// The iceoryx2 service (topic) this type travels on.
    const TOPIC: &'static str;
    /// Stable name of the type; also the schema name of its raw MCAP channel.
    const TYPE_NAME: &'static str;
    /// How many samples a subscriber may queue before the publisher must drop or wait.
    const SUBSCRIBER_BUFFER: usize;
    /// Publishers that may exist at once (a restarted process needs a second slot until the
    /// dead one is cleaned up).
    const MAX_PUBLISHERS: usize = 4;
    /// Whether the topic has one logical source, so that a jump in `trace.seq` means lost
    /// messages (false for topics that many processes publish on).
    const SEQUENCED: bool = true;

    fn trace(&self) -> &Trace;
    fn trace_mut(&mut self) -> &mut Trace;

    /// Sensor time at which the message's data was complete (a scan: its end). Logs use it
    /// as the log time and replay schedules by it.
    fn time_ns(&self) -> u64;

    /// Bytes from the start of the message to the end of its last used element. The bytes
    /// after it are zero in a message built in a zeroed loan, so logs may leave them out.
    fn used_len(&self) -> usize {
        size_of::<Self>()
    }

    fn as_bytes(&self) -> &[u8] {
        bytemuck::bytes_of(self)
    }
}

macro_rules! impl_message {
    ($ty:ty, $topic:literal, $buffer:expr, time = |$t:ident| $time:expr $(, publishers = $pubs:expr, sequenced = $seq:expr)? $(; used = |$m:ident| $used:expr)?) => {
        impl Message for $ty {
            const TOPIC: &'static str = $topic;
            const TYPE_NAME: &'static str = concat!("aeos.", stringify!($ty));
            const SUBSCRIBER_BUFFER: usize = $buffer;
            $(const MAX_PUBLISHERS: usize = $pubs;
            const SEQUENCED: bool = $seq;)?
            fn trace(&self) -> &Trace {
                &self.trace
            }
            fn trace_mut(&mut self) -> &mut Trace {
                &mut self.trace
            }
            fn time_ns(&self) -> u64 {
                let $t = self;
                $time
            }
            $(fn used_len(&self) -> usize {
                let $m = self;
                $used
            })?
        }
    };
}

fn used_prefix<T>(points_offset: usize, len: u32, capacity: usize) -> usize {
    points_offset + (len as usize).min(capacity) * size_of::<T>()
}

impl_message!(LidarPacket, "sensor/lidar", 64, time = |m| m.time_ns
    + m.points().iter().map(|p| p.offset_ns as u64).max().unwrap_or(0);
    used = |m| used_prefix::<RawLidarPoint>(offset_of!(LidarPacket, points), m.len, PACKET_MAX_POINTS));
impl_message!(RawImu, "sensor/imu", 256, time = |m| m.time_ns);
impl_message!(RawEncoder, "sensor/encoder", 256, time = |m| m.time_ns);
impl_message!(LidarScan, "lidar/scan", 4, time = |m| m.end_time_ns;
    used = |m| used_prefix::<ScanPoint>(offset_of!(LidarScan, points), m.len, SCAN_MAX_POINTS));
impl_message!(Imu, "imu", 256, time = |m| m.time_ns);
impl_message!(Encoder, "encoder", 256, time = |m| m.time_ns);
impl_message!(Odometry, "lio/odometry", 64, time = |m| m.time_ns);
impl_message!(RegisteredScan, "lio/registered", 4, time = |m| m.time_ns;
    used = |m| used_prefix::<WorldPoint>(offset_of!(RegisteredScan, points), m.len, SCAN_MAX_POINTS));
impl_message!(Panorama, "map/panorama", 2, time = |m| m.time_ns);
impl_message!(
    UncertaintyProfile,
    "control/uncertainty",
    8,
    time = |m| m.time_ns
);
impl_message!(MotorCommand, "control/motor", 64, time = |m| m.time_ns);
impl_message!(GroundTruth, "sim/ground_truth", 64, time = |m| m.time_ns);
impl_message!(
    ServiceStatus,
    "aeos/status",
    64,
    time = |m| m.trace.origin_time_ns,
    publishers = 32,
    sequenced = false
);

/// Every message type, for code that picks the type from a topic name at run time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MessageKind {
    LidarPacket,
    RawImu,
    RawEncoder,
    LidarScan,
    Imu,
    Encoder,
    Odometry,
    RegisteredScan,
    Panorama,
    UncertaintyProfile,
    MotorCommand,
    GroundTruth,
    ServiceStatus,
}

/// Every topic of the pipeline, in data-flow order.
pub const ALL_TOPICS: [MessageKind; 13] = [
    MessageKind::LidarPacket,
    MessageKind::RawImu,
    MessageKind::RawEncoder,
    MessageKind::LidarScan,
    MessageKind::Imu,
    MessageKind::Encoder,
    MessageKind::Odometry,
    MessageKind::RegisteredScan,
    MessageKind::Panorama,
    MessageKind::UncertaintyProfile,
    MessageKind::MotorCommand,
    MessageKind::GroundTruth,
    MessageKind::ServiceStatus,
];

/// Runs `$body` with `$T` bound to the message type of a [`MessageKind`].
#[macro_export]
macro_rules! with_message_type {
    ($kind:expr, $T:ident => $body:expr) => {{
        use $crate::MessageKind as K;
        match $kind {
            K::LidarPacket => {
                type $T = $crate::LidarPacket;
                $body
            }
            K::RawImu => {
                type $T = $crate::RawImu;
                $body
            }
            K::RawEncoder => {
                type $T = $crate::RawEncoder;
                $body
            }
            K::LidarScan => {
                type $T = $crate::LidarScan;
                $body
            }
            K::Imu => {
                type $T = $crate::Imu;
                $body
            }
            K::Encoder => {
                type $T = $crate::Encoder;
                $body
            }
            K::Odometry => {
                type $T = $crate::Odometry;
                $body
            }
            K::RegisteredScan => {
                type $T = $crate::RegisteredScan;
                $body
            }
            K::Panorama => {
                type $T = $crate::Panorama;
                $body
            }
            K::UncertaintyProfile => {
                type $T = $crate::UncertaintyProfile;
                $body
            }
            K::MotorCommand => {
                type $T = $crate::MotorCommand;
                $body
            }
            K::GroundTruth => {
                type $T = $crate::GroundTruth;
                $body
            }
            K::ServiceStatus => {
                type $T = $crate::ServiceStatus;
                $body
            }
        }
    }};
}

impl MessageKind {
    pub fn topic(self) -> &'static str {
        with_message_type!(self, T => T::TOPIC)
    }

    pub fn type_name(self) -> &'static str {
        with_message_type!(self, T => T::TYPE_NAME)
    }

    pub fn size(self) -> usize {
        with_message_type!(self, T => size_of::<T>())
    }

    pub fn align(self) -> usize {
        with_message_type!(self, T => core::mem::align_of::<T>())
    }

    pub fn from_topic(topic: &str) -> Option<Self> {
        ALL_TOPICS.into_iter().find(|k| k.topic() == topic)
    }

    pub fn from_type_name(name: &str) -> Option<Self> {
        ALL_TOPICS.into_iter().find(|k| k.type_name() == name)
    }

    /// The trace at the start of a message's bytes, or `None` if they are too short.
    pub fn trace_of(bytes: &[u8]) -> Option<Trace> {
        bytes
            .get(..size_of::<Trace>())
            .map(bytemuck::pod_read_unaligned::<Trace>)
    }

    /// The sensor time of a message given as bytes of its full size.
    pub fn time_of(self, bytes: &[u8]) -> Option<u64> {
        with_message_type!(self, T => {
            if bytes.len() != size_of::<T>() {
                return None;
            }
            match bytemuck::try_from_bytes::<T>(bytes) {
                Ok(m) => Some(m.time_ns()),
                Err(_) => Some(bytemuck::pod_read_unaligned::<T>(bytes).time_ns()),
            }
        })
    }

    /// The used length of a message given as (aligned or not) bytes of its full size.
    pub fn used_len_of(self, bytes: &[u8]) -> Option<usize> {
        with_message_type!(self, T => {
            if bytes.len() != size_of::<T>() {
                return None;
            }
            match bytemuck::try_from_bytes::<T>(bytes) {
                Ok(m) => Some(m.used_len()),
                Err(_) => Some(bytemuck::pod_read_unaligned::<T>(bytes).used_len()),
            }
        })
    }
}
