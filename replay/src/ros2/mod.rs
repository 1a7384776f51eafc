//! ROS 2 bags in and out: a real flight recorded with `ros2 bag record` (MCAP storage, CDR)
//! imported into the flight format, and a flight exported as a bag that rviz2, Foxglove and
//! evo open. Messages are decoded with `cdr-encoding` into serde types of the standard
//! messages ([`msgs`]); a PointCloud2's fields are read by the layout it declares.

mod bag;
pub mod cdr;
mod definitions;
pub(crate) mod error;
mod export;
mod import;
mod mapping;
mod metadata_yaml;
pub mod msgs;
pub mod point_cloud;
mod trajectory;

pub use bag::{Bag, BagMessage, BagTopic};
pub use error::BagError;
pub use export::{
    BagWriter, ExportReport, IMU_TOPIC, LIDAR_TOPIC, ODOMETRY_TOPIC, REGISTERED_TOPIC, ROTOR_TOPIC,
    TRUTH_TOPIC,
};
pub use import::{import_bag, ImportReport, Roles, IMPORT_TICKS_PER_REV};
pub use mapping::{AccelUnitChoice, TopicMapping};
pub use point_cloud::PointTime;
pub use trajectory::{odometry_poses, StampedPose};
