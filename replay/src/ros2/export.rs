//! A flight as a ROS 2 bag (MCAP storage, CDR, with `metadata.yaml`): the estimate as
//! `nav_msgs/msg/Odometry` and its registered scans, the raw LiDAR in livox_ros_driver2's
//! PointCloud2 layout, the IMU, the rotor as a JointState, the ground truth, and the frames
//! world -> body -> motor_base -> rotor -> lidar on `/tf` and `/tf_static`.

use std::collections::{BTreeMap, HashMap};
use std::f64::consts::TAU;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use aeos_types::{
    AccelUnit, GroundTruth, GyroUnit, LidarPacket, Mounting, RawEncoder, RawImu, RegisteredScan,
    RigidTransform,
};
use mcap::records::MessageHeader;

use crate::ros2::cdr::encode_into;
use crate::ros2::msgs::{
    self, Header, JointState, Odometry, PointCloud2, PointField, Pose, PoseWithCovariance,
    Quaternion, TfMessage, Time, Transform, TransformStamped, Twist, TwistWithCovariance, Vector3,
};
use crate::ros2::{definitions, metadata_yaml, BagError};

pub const ODOMETRY_TOPIC: &str = "/aeos/odometry";
pub const REGISTERED_TOPIC: &str = "/aeos/registered";
pub const LIDAR_TOPIC: &str = "/livox/lidar";
pub const IMU_TOPIC: &str = "/livox/imu";
pub const ROTOR_TOPIC: &str = "/rotor/joint_states";
pub const TRUTH_TOPIC: &str = "/ground_truth";
pub const ROTOR_JOINT: &str = "rotor";

pub const WORLD_FRAME: &str = "world";
pub const BODY_FRAME: &str = "body";
pub const MOTOR_BASE_FRAME: &str = "motor_base";
pub const ROTOR_FRAME: &str = "rotor";
pub const LIDAR_FRAME: &str = "lidar";

/// What an export wrote, per topic.
#[derive(Debug, Clone, Default)]
pub struct ExportReport {
    pub dir: PathBuf,
    pub file: PathBuf,
    pub topics: BTreeMap<&'static str, (&'static str, u64)>,
}

/// Writes a bag directory message by message; [`BagWriter::finish`] writes its metadata.
pub struct BagWriter {
    dir: PathBuf,
    file: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<&'static str, u16>,
    counts: BTreeMap<&'static str, (&'static str, u64)>,
    mounting: Mounting,
    first_ns: Option<u64>,
    last_ns: u64,
    cdr: Vec<u8>,
    cloud: Vec<u8>,
}

impl BagWriter {
    /// Creates `dir/<dir name>_0.mcap`; `dir` must exist.
    pub fn create(dir: &Path, mounting: Mounting) -> Result<Self, BagError> {
        let name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .filter(|n| !n.is_empty())
            .unwrap_or("flight");
        let file = dir.join(format!("{name}_0.mcap"));
        let io = |error| BagError::Io {
            path: file.clone(),
            error,
        };
        let out = File::create(&file).map_err(io)?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("aeos-replay ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::new(out))
            .map_err(|e| write_error(&file, e))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            file,
            writer,
            channels: HashMap::new(),
            counts: BTreeMap::new(),
            mounting,
            first_ns: None,
            last_ns: 0,
            cdr: Vec::new(),
            cloud: Vec::new(),
        })
    }

    fn write<T: serde::Serialize>(
        &mut self,
        topic: &'static str,
        msgtype: &'static str,
        time_ns: u64,
        message: &T,
    ) -> Result<(), BagError> {
        if self.first_ns.is_none() {
            self.first_ns = Some(time_ns);
            self.write_static(time_ns)?;
        }
        self.last_ns = self.last_ns.max(time_ns);
        let mut cdr = std::mem::take(&mut self.cdr);
        let encoded = encode_into(message, &mut cdr).map_err(|e| BagError::Write {
            path: self.file.clone(),
            reason: format!("{topic}: {e}"),
        });
        let result = encoded.and_then(|()| {
            let channel = self.channel(topic, msgtype)?;
            let count = self.counts.entry(topic).or_insert((msgtype, 0));
            count.1 += 1;
            let header = MessageHeader {
                channel_id: channel,
                sequence: count.1 as u32,
                log_time: time_ns,
                publish_time: time_ns,
            };
            self.writer
                .write_to_known_channel(&header, &cdr)
                .map_err(|e| write_error(&self.file, e))
        });
        self.cdr = cdr;
        result
    }

    fn channel(&mut self, topic: &'static str, msgtype: &'static str) -> Result<u16, BagError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let definition = match msgtype {
            msgs::POINT_CLOUD2 => definitions::point_cloud2(),
            msgs::IMU => definitions::imu(),
            msgs::JOINT_STATE => definitions::joint_state(),
            msgs::ODOMETRY => definitions::odometry(),
            _ => definitions::tf_message(),
        };
        let schema = self
            .writer
            .add_schema(msgtype, "ros2msg", definition.as_bytes())
            .map_err(|e| write_error(&self.file, e))?;
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
        let id = self
            .writer
            .add_channel(schema, topic, "cdr", &metadata)
            .map_err(|e| write_error(&self.file, e))?;
        self.channels.insert(topic, id);
        Ok(id)
    }

    fn write_static(&mut self, time_ns: u64) -> Result<(), BagError> {
        let transforms = vec![
            transform_stamped(
                time_ns,
                BODY_FRAME,
                MOTOR_BASE_FRAME,
                &self.mounting.body_from_motor_base,
            ),
            transform_stamped(
                time_ns,
                ROTOR_FRAME,
                LIDAR_FRAME,
                &self.mounting.rotor_from_lidar,
            ),
        ];
        self.write(
            "/tf_static",
            msgs::TF_MESSAGE,
            time_ns,
            &TfMessage { transforms },
        )
    }

    /// One packet as one PointCloud2 in livox_ros_driver2's layout (x, y, z, intensity
    /// float32, tag, line uint8, timestamp float64 ns since the epoch), stamped at the packet.
    pub fn lidar_packet(&mut self, packet: &LidarPacket) -> Result<(), BagError> {
        const STEP: usize = 26;
        let points = packet.points();
        self.cloud.clear();
        self.cloud.reserve(points.len() * STEP);
        for p in points {
            for v in [p.x, p.y, p.z, p.intensity] {
                self.cloud.extend_from_slice(&v.to_le_bytes());
            }
            self.cloud.push(p.tag.min(255) as u8);
            self.cloud.push(0);
            let time = (packet.time_ns + u64::from(p.offset_ns)) as f64;
            self.cloud.extend_from_slice(&time.to_le_bytes());
        }
        let field = |name: &str, offset, datatype| PointField {
            name: name.into(),
            offset,
            datatype,
            count: 1,
        };
        let data = std::mem::take(&mut self.cloud);
        let cloud = PointCloud2 {
            header: header(packet.time_ns, LIDAR_FRAME),
            height: 1,
            width: points.len() as u32,
            fields: vec![
                field("x", 0, 7),
                field("y", 4, 7),
                field("z", 8, 7),
                field("intensity", 12, 7),
                field("tag", 16, 2),
                field("line", 17, 2),
                field("timestamp", 18, 8),
            ],
            is_bigendian: false,
            point_step: STEP as u32,
            row_step: (STEP * points.len()) as u32,
            data: &data,
            is_dense: true,
        };
        let result = self.write(LIDAR_TOPIC, msgs::POINT_CLOUD2, packet.time_ns, &cloud);
        self.cloud = data;
        result
    }

    /// The IMU in m/s² and rad/s, as ROS has it.
    pub fn imu(&mut self, imu: &RawImu) -> Result<(), BagError> {
        let accel_scale = if imu.accel_unit == AccelUnit::StandardGravity as u32 {
            aeos_types::STANDARD_GRAVITY_M_S2
        } else {
            1.0
        };
        let gyro_scale = if imu.gyro_unit == GyroUnit::DegreesPerSecond as u32 {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        };
        let vector = |v: [f64; 3], s: f64| Vector3 {
            x: v[0] * s,
            y: v[1] * s,
            z: v[2] * s,
        };
        let mut unknown = [0.0; 9];
        unknown[0] = -1.0;
        let message = msgs::Imu {
            header: header(imu.time_ns, BODY_FRAME),
            orientation: Quaternion::default(),
            orientation_covariance: unknown,
            angular_velocity: vector(imu.gyro, gyro_scale),
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration: vector(imu.accel, accel_scale),
            linear_acceleration_covariance: [0.0; 9],
        };
        self.write(IMU_TOPIC, msgs::IMU, imu.time_ns, &message)
    }

    /// The rotor angle in [0, 2π) as joint `rotor`, and its transform motor_base -> rotor.
    pub fn encoder(&mut self, encoder: &RawEncoder) -> Result<(), BagError> {
        if encoder.ticks_per_rev == 0 {
            return Ok(());
        }
        let angle = f64::from(encoder.ticks) / f64::from(encoder.ticks_per_rev) * TAU;
        let joint = JointState {
            header: header(encoder.time_ns, MOTOR_BASE_FRAME),
            name: vec![ROTOR_JOINT.into()],
            position: vec![angle],
            velocity: Vec::new(),
            effort: Vec::new(),
        };
        self.write(ROTOR_TOPIC, msgs::JOINT_STATE, encoder.time_ns, &joint)?;
        let rotor = RigidTransform::new(glam::DQuat::from_rotation_z(angle), glam::DVec3::ZERO);
        let tf = TfMessage {
            transforms: vec![transform_stamped(
                encoder.time_ns,
                MOTOR_BASE_FRAME,
                ROTOR_FRAME,
                &rotor,
            )],
        };
        self.write("/tf", msgs::TF_MESSAGE, encoder.time_ns, &tf)
    }

    /// The estimate: its pose and covariance (reordered to ROS's position-then-rotation),
    /// its velocity in the body frame, and the transform world -> body.
    pub fn odometry(&mut self, odometry: &aeos_types::Odometry) -> Result<(), BagError> {
        let pose = RigidTransform::from_position_xyzw(odometry.position, odometry.orientation);
        let velocity_in_body = pose.rotation.inverse() * glam::DVec3::from_array(odometry.velocity);
        let mut covariance = [0.0; 36];
        // Ours is (rotation, position); ROS's is (position, rotation).
        for (row, covariance_row) in covariance.chunks_exact_mut(6).enumerate() {
            for (col, c) in covariance_row.iter_mut().enumerate() {
                let ours = |i: usize| (i + 3) % 6;
                *c = odometry.covariance[ours(row) * 6 + ours(col)];
            }
        }
        let message = Odometry {
            header: header(odometry.time_ns, WORLD_FRAME),
            child_frame_id: BODY_FRAME.into(),
            pose: PoseWithCovariance {
                pose: pose_of(&pose),
                covariance,
            },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: Vector3 {
                        x: velocity_in_body.x,
                        y: velocity_in_body.y,
                        z: velocity_in_body.z,
                    },
                    angular: Vector3::default(),
                },
                covariance: [0.0; 36],
            },
        };
        self.write(ODOMETRY_TOPIC, msgs::ODOMETRY, odometry.time_ns, &message)?;
        let tf = TfMessage {
            transforms: vec![transform_stamped(
                odometry.time_ns,
                WORLD_FRAME,
                BODY_FRAME,
                &pose,
            )],
        };
        self.write("/tf", msgs::TF_MESSAGE, odometry.time_ns, &tf)
    }

    /// A deskewed scan in the world frame: x, y, z, intensity float32.
    pub fn registered(&mut self, scan: &RegisteredScan) -> Result<(), BagError> {
        let points = scan.points();
        self.cloud.clear();
        self.cloud.extend_from_slice(bytemuck::cast_slice(points));
        let field = |name: &str, offset| PointField {
            name: name.into(),
            offset,
            datatype: 7,
            count: 1,
        };
        let data = std::mem::take(&mut self.cloud);
        let cloud = PointCloud2 {
            header: header(scan.time_ns, WORLD_FRAME),
            height: 1,
            width: points.len() as u32,
            fields: vec![
                field("x", 0),
                field("y", 4),
                field("z", 8),
                field("intensity", 12),
            ],
            is_bigendian: false,
            point_step: 16,
            row_step: 16 * points.len() as u32,
            data: &data,
            is_dense: true,
        };
        let result = self.write(REGISTERED_TOPIC, msgs::POINT_CLOUD2, scan.time_ns, &cloud);
        self.cloud = data;
        result
    }

    /// The simulator's truth as an Odometry of frame world, child `body`.
    pub fn truth(&mut self, truth: &GroundTruth) -> Result<(), BagError> {
        let pose = RigidTransform::from_position_xyzw(truth.position, truth.orientation);
        let v = pose.rotation.inverse() * glam::DVec3::from_array(truth.velocity);
        let message = Odometry {
            header: header(truth.time_ns, WORLD_FRAME),
            child_frame_id: BODY_FRAME.into(),
            pose: PoseWithCovariance {
                pose: pose_of(&pose),
                covariance: [0.0; 36],
            },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: Vector3 {
                        x: v.x,
                        y: v.y,
                        z: v.z,
                    },
                    angular: Vector3::default(),
                },
                covariance: [0.0; 36],
            },
        };
        self.write(TRUTH_TOPIC, msgs::ODOMETRY, truth.time_ns, &message)
    }

    /// Writes the summary and `metadata.yaml`.
    pub fn finish(mut self) -> Result<ExportReport, BagError> {
        self.writer
            .finish()
            .map_err(|e| write_error(&self.file, e))?;
        let file_name = self
            .file
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        let entries: Vec<metadata_yaml::TopicEntry<'_>> = self
            .counts
            .iter()
            .map(|(name, (msgtype, messages))| metadata_yaml::TopicEntry {
                name,
                msgtype,
                messages: *messages,
            })
            .collect();
        let text = metadata_yaml::write(
            &file_name,
            self.first_ns.unwrap_or(0),
            self.last_ns,
            &entries,
        );
        let path = self.dir.join("metadata.yaml");
        std::fs::write(&path, text).map_err(|error| BagError::Io { path, error })?;
        Ok(ExportReport {
            dir: self.dir,
            file: self.file,
            topics: self.counts,
        })
    }
}

fn header(time_ns: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_ns(time_ns),
        frame_id: frame.into(),
    }
}

fn pose_of(t: &RigidTransform) -> Pose {
    let q = t.rotation;
    Pose {
        position: Vector3 {
            x: t.translation.x,
            y: t.translation.y,
            z: t.translation.z,
        },
        orientation: Quaternion {
            x: q.x,
            y: q.y,
            z: q.z,
            w: q.w,
        },
    }
}

fn transform_stamped(
    time_ns: u64,
    parent: &str,
    child: &str,
    t: &RigidTransform,
) -> TransformStamped {
    let pose = pose_of(t);
    TransformStamped {
        header: header(time_ns, parent),
        child_frame_id: child.into(),
        transform: Transform {
            translation: pose.position,
            rotation: pose.orientation,
        },
    }
}

fn write_error(path: &Path, e: mcap::McapError) -> BagError {
    BagError::Write {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}
