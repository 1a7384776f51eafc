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

pub use bag::{Bag, BagMessageRef, BagTopic};
pub use error::BagError;
pub use export::{
    BagWriter, ExportReport, IMU_TOPIC, LIDAR_TOPIC, ODOMETRY_TOPIC, REGISTERED_TOPIC, ROTOR_TOPIC,
    TRUTH_TOPIC,
};
pub use import::{import_bag, ImportReport, Roles, IMPORT_TICKS_PER_REV};
pub use mapping::{AccelUnitChoice, TopicMapping};
pub use point_cloud::PointTime;
pub use trajectory::{odometry_poses, StampedPose};

/// Every decoder of a ROS 2 message, run on one input: the fuzz target (`fuzz/`) and its
/// smoke test call this. It must return, whatever the bytes.
#[doc(hidden)]
pub fn decode_untrusted(data: &[u8]) -> usize {
    use point_cloud::CloudLayout;
    let mut decoded = 0;
    if let Ok(cloud) = cdr::decode::<msgs::PointCloud2<'_>>(data) {
        decoded += 1;
        for time in [None, Some(PointTime::Stamp), Some(PointTime::AbsoluteNs)] {
            if let Ok(layout) = CloudLayout::of(&cloud, time, None) {
                let mut points = Vec::new();
                if layout.read_points(&cloud, &mut points).is_ok() {
                    decoded += points.len();
                }
            }
        }
    }
    decoded += usize::from(cdr::decode::<msgs::CustomMsg>(data).is_ok());
    decoded += usize::from(cdr::decode::<msgs::Imu>(data).is_ok());
    decoded += usize::from(cdr::decode::<msgs::JointState>(data).is_ok());
    decoded += usize::from(cdr::decode::<msgs::Odometry>(data).is_ok());
    decoded += usize::from(cdr::decode::<msgs::TfMessage>(data).is_ok());
    decoded
}
