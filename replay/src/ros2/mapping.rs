//! Which topic of a bag is which sensor, and the conventions of the data on them: from
//! flags, a small YAML file, or the bag's topic types when there is only one candidate.

use std::path::Path;

use aeos_types::AccelUnit;
use yaml_rust2::{Yaml, YamlLoader};

use crate::ros2::bag::{topic_list, BagTopic};
use crate::ros2::error::readable_as;
use crate::ros2::import::Roles;
use crate::ros2::msgs;
use crate::ros2::point_cloud::PointTime;
use crate::ros2::trajectory::StampedPose;
use crate::ros2::BagError;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AccelUnitChoice {
    /// By the first sample's magnitude: below 3 it is in g.
    Auto,
    G,
    MetersPerSecond2,
}

impl AccelUnitChoice {
    pub fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "auto" => Self::Auto,
            "g" => Self::G,
            "m/s2" | "m/s^2" => Self::MetersPerSecond2,
            _ => return None,
        })
    }

    pub fn unit(self) -> Option<AccelUnit> {
        match self {
            Self::Auto => None,
            Self::G => Some(AccelUnit::StandardGravity),
            Self::MetersPerSecond2 => Some(AccelUnit::MetersPerSecond2),
        }
    }
}

/// The mapping of a bag's topics to the flight's sensors. Every field is optional: a topic
/// left out is found by type (one PointCloud2 or CustomMsg, one Imu, one JointState; with
/// several, `/livox/lidar` and `/livox/imu` are preferred), the truth only by name
/// (`/ground_truth`, `/groundtruth`) since an Odometry in a bag is usually an estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicMapping {
    pub lidar: Option<String>,
    pub imu: Option<String>,
    pub rotor: Option<String>,
    /// The rotor's joint in the JointState (default: its only joint).
    pub rotor_joint: Option<String>,
    pub truth: Option<String>,
    /// The point-time convention (default: by the time field's name).
    pub point_time: Option<PointTime>,
    /// The point-time field when it is not one of the known names.
    pub point_time_field: Option<String>,
    pub imu_accel_unit: Option<AccelUnitChoice>,
    /// The rotor angle of a bag without a rotor topic (a LiDAR fixed to the body), rad.
    pub fixed_rotor_angle_rad: f64,
    /// A ground truth from outside the bag (a TUM file), in time order; used in place of a
    /// truth topic.
    pub truth_poses: Vec<StampedPose>,
}

impl Default for TopicMapping {
    fn default() -> Self {
        Self {
            lidar: None,
            imu: None,
            rotor: None,
            rotor_joint: None,
            truth: None,
            point_time: None,
            point_time_field: None,
            imu_accel_unit: None,
            fixed_rotor_angle_rad: 0.0,
            truth_poses: Vec::new(),
        }
    }
}

const KEYS: &str = "lidar, imu, rotor, rotor_joint, truth, point_time, point_time_field, imu_accel_unit, fixed_rotor_angle_rad";

impl TopicMapping {
    /// Reads a mapping file: a YAML map of the keys above, each optional.
    pub fn from_yaml(path: &Path, text: &str) -> Result<Self, BagError> {
        let bad = |reason: String| BagError::BadMetadata {
            path: path.to_path_buf(),
            reason,
        };
        let docs = YamlLoader::load_from_str(text).map_err(|e| bad(e.to_string()))?;
        let mut mapping = Self::default();
        let Some(Yaml::Hash(map)) = docs.first() else {
            return Err(bad(format!("expected a map with the keys {KEYS}")));
        };
        for (key, value) in map {
            let key = key.as_str().unwrap_or("");
            let text = || {
                value
                    .as_str()
                    .map(str::to_string)
                    .ok_or_else(|| bad(format!("{key}: expected a string")))
            };
            match key {
                "lidar" => mapping.lidar = Some(text()?),
                "imu" => mapping.imu = Some(text()?),
                "rotor" => mapping.rotor = Some(text()?),
                "rotor_joint" => mapping.rotor_joint = Some(text()?),
                "truth" => mapping.truth = Some(text()?),
                "point_time_field" => mapping.point_time_field = Some(text()?),
                "point_time" => {
                    let name = text()?;
                    mapping.point_time = Some(PointTime::parse(&name).ok_or_else(|| {
                        bad(format!(
                            "point_time {name:?} is not one of {}",
                            PointTime::NAMES
                        ))
                    })?);
                }
                "imu_accel_unit" => {
                    let name = text()?;
                    mapping.imu_accel_unit =
                        Some(AccelUnitChoice::parse(&name).ok_or_else(|| {
                            bad(format!("imu_accel_unit {name:?} is not auto, g or m/s2"))
                        })?);
                }
                "fixed_rotor_angle_rad" => {
                    mapping.fixed_rotor_angle_rad = value
                        .as_f64()
                        .or_else(|| value.as_i64().map(|v| v as f64))
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| bad(format!("{key}: expected a number")))?;
                }
                other => return Err(bad(format!("unknown key {other:?} (known: {KEYS})"))),
            }
        }
        Ok(mapping)
    }

    /// Picks each role's topic in `topics`, checking types and encodings.
    pub fn resolve(&self, bag: &Path, topics: &[BagTopic]) -> Result<Roles, BagError> {
        let available = || topic_list(topics);
        let pick = |role: &'static str,
                    explicit: &Option<String>,
                    types: &[&str],
                    preferred: &[&str],
                    required: bool|
         -> Result<Option<String>, BagError> {
            let readable = readable_as(role);
            if let Some(name) = explicit {
                let topic = topics.iter().find(|t| &t.name == name).ok_or_else(|| {
                    BagError::MissingTopic {
                        path: bag.to_path_buf(),
                        topic: name.clone(),
                        available: available(),
                    }
                })?;
                if !types.contains(&topic.msgtype.as_str()) {
                    return Err(BagError::UnknownType {
                        path: bag.to_path_buf(),
                        topic: name.clone(),
                        msgtype: topic.msgtype.clone(),
                        role,
                        available: available(),
                    });
                }
                if topic.encoding != "cdr" {
                    return Err(BagError::NotCdr {
                        path: bag.to_path_buf(),
                        topic: name.clone(),
                        encoding: topic.encoding.clone(),
                    });
                }
                return Ok(Some(name.clone()));
            }
            let candidates: Vec<&BagTopic> = topics
                .iter()
                .filter(|t| types.contains(&t.msgtype.as_str()) && t.encoding == "cdr")
                // The truth only by name: an Odometry in a bag is usually an estimate.
                .filter(|t| role != "truth" || preferred.contains(&t.name.as_str()))
                .collect();
            match candidates.as_slice() {
                [one] => Ok(Some(one.name.clone())),
                [] if !required => Ok(None),
                [] => Err(BagError::AmbiguousTopic {
                    path: bag.to_path_buf(),
                    role,
                    reason: format!("no topic of type {readable}"),
                    available: available(),
                }),
                several => match several
                    .iter()
                    .find(|t| preferred.contains(&t.name.as_str()))
                {
                    Some(t) => Ok(Some(t.name.clone())),
                    None => Err(BagError::AmbiguousTopic {
                        path: bag.to_path_buf(),
                        role,
                        reason: format!("{} topics of type {readable}", several.len()),
                        available: available(),
                    }),
                },
            }
        };
        let lidar = pick(
            "lidar",
            &self.lidar,
            &[msgs::POINT_CLOUD2, msgs::LIVOX_CUSTOM_MSG],
            &["/livox/lidar"],
            true,
        )?
        .unwrap_or_default();
        let imu = pick("imu", &self.imu, &[msgs::IMU], &["/livox/imu"], true)?.unwrap_or_default();
        let rotor = pick("rotor", &self.rotor, &[msgs::JOINT_STATE], &[], false)?;
        let truth = if !self.truth_poses.is_empty() {
            None
        } else {
            pick(
                "truth",
                &self.truth,
                &[msgs::ODOMETRY],
                &["/ground_truth", "/groundtruth"],
                false,
            )?
        };
        Ok(Roles {
            lidar,
            imu,
            rotor,
            truth,
        })
    }
}
