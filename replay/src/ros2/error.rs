use std::path::PathBuf;

use crate::ros2::cdr::CdrError;
use crate::ros2::point_cloud::CloudError;
use crate::LogError;

/// Why a ROS 2 bag could not be read, imported or written; each names the file, and a
/// message's topic, index and field where one is at fault.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: a bag directory needs its metadata.yaml, and this one has none (to read one MCAP file without it, pass the .mcap file itself)")]
    NoMetadata { path: PathBuf },
    #[error("{path}: unreadable: {reason}")]
    BadMetadata { path: PathBuf, reason: String },
    #[error("{path}: SQLite3 storage (.db3) is not read; convert the bag to MCAP first (`ros2 bag convert` or `rosbags-convert --dst-storage mcap`)")]
    Sqlite { path: PathBuf },
    #[error("{path}: a bag compressed file by file is not read; decompress it first (`ros2 bag decompress`)")]
    CompressedFile { path: PathBuf },
    #[error(transparent)]
    Log(#[from] LogError),
    #[error("{path}: topic {topic:?} is not in the bag (it has: {available})")]
    MissingTopic {
        path: PathBuf,
        topic: String,
        available: String,
    },
    #[error("{path}: topic {topic:?} has type {msgtype:?}, which is not read as {role} (read: {}); the bag's topics: {available}", readable_as(role))]
    UnknownType {
        path: PathBuf,
        topic: String,
        msgtype: String,
        role: &'static str,
        available: String,
    },
    #[error("{path}: topic {topic:?} has encoding {encoding:?}; only cdr is read")]
    NotCdr {
        path: PathBuf,
        topic: String,
        encoding: String,
    },
    #[error("{path}: {role}: {reason}; the bag's topics: {available}. Name the topic with --{role}-topic or a --topics file")]
    AmbiguousTopic {
        path: PathBuf,
        role: &'static str,
        reason: String,
        available: String,
    },
    #[error("topic {topic:?} message {index}: {error}")]
    Cdr {
        topic: String,
        index: u64,
        error: CdrError,
    },
    #[error("topic {topic:?} message {index}: {error}")]
    Cloud {
        topic: String,
        index: u64,
        error: CloudError,
    },
    #[error("topic {topic:?} message {index}: field {field}: {reason}")]
    Field {
        topic: String,
        index: u64,
        field: &'static str,
        reason: String,
    },
    #[error("topic {topic:?} message {index}: header.stamp {got_ns} ns is before the previous message's {previous_ns} ns; message skipped")]
    StampBack {
        topic: String,
        index: u64,
        previous_ns: u64,
        got_ns: u64,
    },
    #[error("{path}: writing the bag failed: {reason}")]
    Write { path: PathBuf, reason: String },
}

/// The message types read in a role.
pub fn readable_as(role: &str) -> &'static str {
    match role {
        "lidar" => "sensor_msgs/msg/PointCloud2, livox_ros_driver2/msg/CustomMsg",
        "imu" => "sensor_msgs/msg/Imu",
        "rotor" => "sensor_msgs/msg/JointState",
        _ => "nav_msgs/msg/Odometry",
    }
}
