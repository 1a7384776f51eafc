//! A bag's `nav_msgs/msg/Odometry` topic as a trajectory (a robot's `/odom`, an estimate, a
//! ground truth), for TUM files and APE.

use crate::ros2::bag::{topic_list, Bag};
use crate::ros2::cdr::decode;
use crate::ros2::msgs::{self, Odometry};
use crate::ros2::BagError;

/// One pose of a trajectory: header stamp, position, orientation (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    pub time_ns: u64,
    pub position: [f64; 3],
    pub orientation: [f64; 4],
}

/// The poses on `topic`, which must be an Odometry topic. A message that does not decode is
/// an error naming its index; a truncated bag gives the poses before the damage and the
/// error that ended it.
pub fn odometry_poses(
    bag: &Bag,
    topic: &str,
) -> Result<(Vec<StampedPose>, Option<BagError>), BagError> {
    let topics = bag.topics()?;
    let available = || topic_list(&topics);
    let found = topics
        .iter()
        .find(|t| t.name == topic)
        .ok_or_else(|| BagError::MissingTopic {
            path: bag.path().to_path_buf(),
            topic: topic.to_string(),
            available: available(),
        })?;
    if found.msgtype != msgs::ODOMETRY {
        return Err(BagError::UnknownType {
            path: bag.path().to_path_buf(),
            topic: topic.to_string(),
            msgtype: found.msgtype.clone(),
            role: "a trajectory",
            available: available(),
        });
    }
    let mut poses = Vec::new();
    let ended_by = bag.for_each_message(|message| {
        if message.topic != topic {
            return Ok(());
        }
        let odometry: Odometry = decode(message.data).map_err(|error| BagError::Cdr {
            topic: topic.to_string(),
            index: message.index,
            error,
        })?;
        let p = odometry.pose.pose.position;
        let q = odometry.pose.pose.orientation;
        poses.push(StampedPose {
            time_ns: odometry.header.stamp.to_ns().unwrap_or(message.log_time_ns),
            position: [p.x, p.y, p.z],
            orientation: [q.x, q.y, q.z, q.w],
        });
        Ok(())
    })?;
    Ok((poses, ended_by))
}
