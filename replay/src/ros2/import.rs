//! A ROS 2 bag into the project's flight format: the LiDAR topic (PointCloud2 of any layout,
//! or Livox CustomMsg) as `sensor/lidar` packets, the IMU as `sensor/imu`, the rotor's
//! JointState as `sensor/encoder` (a constant angle when the bag has no rotor), and an
//! Odometry topic as `sim/ground_truth` when one is named.

use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::path::Path;

use aeos_types::{
    AccelUnit, GroundTruth, GyroUnit, LidarPacket, MessageKind, RawEncoder, RawImu, RawLidarPoint,
    SensorModel, PACKET_MAX_POINTS,
};

use crate::ros2::bag::{Bag, BagMessageRef, BagTopic};
use crate::ros2::cdr::decode;
use crate::ros2::mapping::{AccelUnitChoice, TopicMapping};
use crate::ros2::msgs::{self, CustomMsg, Header, JointState, Odometry, PointCloud2};
use crate::ros2::point_cloud::{CloudLayout, TimedPoint};
use crate::ros2::BagError;
use crate::{FlightWriter, MessageBuf, WriterOptions};

/// Encoder ticks per turn of an imported rotor angle: 2^24, 0.37 µrad a tick, and a
/// multiple of every power-of-two encoder, so that such an encoder's angles come back exact.
pub const IMPORT_TICKS_PER_REV: u32 = 1 << 24;

/// What was imported, and what was skipped and why.
#[derive(Debug, Clone, Default)]
pub struct ImportReport {
    pub lidar_topic: String,
    pub imu_topic: String,
    pub rotor_topic: Option<String>,
    pub truth_topic: Option<String>,
    pub lidar_messages: u64,
    pub packets: u64,
    pub points: u64,
    pub imu: u64,
    pub encoder: u64,
    pub truth: u64,
    /// Messages of the bag on topics not imported.
    pub other_messages: u64,
    /// Per kind of problem: how many, and the first one in full.
    pub problems: BTreeMap<&'static str, (u64, String)>,
    /// An error that ended the bag early (truncated or corrupt); what came before is kept.
    pub ended_by: Option<String>,
    pub first_ns: u64,
    pub last_ns: u64,
}

impl ImportReport {
    pub fn problem_count(&self) -> u64 {
        self.problems.values().map(|(n, _)| n).sum()
    }

    fn problem(&mut self, kind: &'static str, error: &BagError) {
        let entry = self.problems.entry(kind).or_insert((0, String::new()));
        if entry.0 == 0 {
            tracing::warn!("{error} (further problems of this kind are counted, not logged)");
            entry.1 = error.to_string();
        }
        entry.0 += 1;
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Lidar,
    Imu,
    Rotor,
    Truth,
}

/// Converts `bag` into a flight log at `out`, flown with `sensor`.
pub fn import_bag(
    bag: &Bag,
    mapping: &TopicMapping,
    sensor: &SensorModel,
    out: &Path,
) -> Result<ImportReport, BagError> {
    let topics = bag.topics()?;
    let roles = mapping.resolve(bag.path(), &topics)?;
    let mut writer = FlightWriter::create(
        out,
        WriterOptions {
            sensor: Some(sensor.clone()),
            // Foxglove opens the bag itself; views of its raw packets would double the file.
            foxglove_views: false,
            ..WriterOptions::default()
        },
    )?;
    let mut importer = Importer::new(mapping, &roles, &topics);
    let ended_by = bag.for_each_message(|message| {
        importer.truth_until(message.log_time_ns, &mut writer)?;
        importer.message(&message, &mut writer)
    })?;
    if let Some(e) = ended_by {
        tracing::warn!("{e}; the messages before it are imported");
        importer.report.ended_by = Some(e.to_string());
    }
    importer.finish(&mut writer)?;
    writer.finish()?;
    Ok(importer.report)
}

/// The topics a mapping picked, by name.
#[derive(Debug, Clone, Default)]
pub struct Roles {
    pub lidar: String,
    pub imu: String,
    pub rotor: Option<String>,
    pub truth: Option<String>,
}

struct Importer<'a> {
    mapping: &'a TopicMapping,
    roles: BTreeMap<String, Role>,
    lidar_is_custom: bool,
    report: ImportReport,
    buf: MessageBuf,
    packet: MessageBuf,
    points: Vec<TimedPoint>,
    seq: [u64; 4],
    last_stamp: [Option<u64>; 4],
    accel_unit: Option<AccelUnit>,
    rotor_joint: Option<usize>,
    rotor_angle: f64,
    rotor_speed: f64,
    next_truth_pose: usize,
}

impl<'a> Importer<'a> {
    fn new(mapping: &'a TopicMapping, roles: &Roles, topics: &[BagTopic]) -> Self {
        let mut by_name = BTreeMap::from([
            (roles.lidar.clone(), Role::Lidar),
            (roles.imu.clone(), Role::Imu),
        ]);
        if let Some(r) = &roles.rotor {
            by_name.insert(r.clone(), Role::Rotor);
        }
        if let Some(t) = &roles.truth {
            by_name.insert(t.clone(), Role::Truth);
        }
        let lidar_is_custom = topics
            .iter()
            .any(|t| t.name == roles.lidar && t.msgtype == msgs::LIVOX_CUSTOM_MSG);
        Self {
            mapping,
            roles: by_name,
            lidar_is_custom,
            report: ImportReport {
                lidar_topic: roles.lidar.clone(),
                imu_topic: roles.imu.clone(),
                rotor_topic: roles.rotor.clone(),
                truth_topic: roles.truth.clone(),
                first_ns: u64::MAX,
                ..ImportReport::default()
            },
            buf: MessageBuf::new(MessageKind::RawImu),
            packet: MessageBuf::new(MessageKind::LidarPacket),
            points: Vec::new(),
            seq: [0; 4],
            last_stamp: [None; 4],
            accel_unit: mapping.imu_accel_unit.and_then(AccelUnitChoice::unit),
            rotor_joint: None,
            rotor_angle: mapping.fixed_rotor_angle_rad,
            rotor_speed: 0.0,
            next_truth_pose: 0,
        }
    }

    fn message(&mut self, m: &BagMessageRef, writer: &mut FlightWriter) -> Result<(), BagError> {
        let Some(&role) = self.roles.get(m.topic) else {
            self.report.other_messages += 1;
            return Ok(());
        };
        let result = match role {
            Role::Lidar if self.lidar_is_custom => self.custom_msg(m, writer),
            Role::Lidar => self.point_cloud(m, writer),
            Role::Imu => self.imu(m, writer),
            Role::Rotor => self.rotor(m, writer),
            Role::Truth => self.truth(m, writer),
        };
        match result {
            Err(e @ (BagError::Log(_) | BagError::Io { .. } | BagError::Write { .. })) => Err(e),
            Err(e) => {
                self.report.problem(problem_kind(&e), &e);
                Ok(())
            }
            Ok(()) => Ok(()),
        }
    }

    /// Writes the poses of an outside truth up to `time_ns`, so that the truth is
    /// interleaved with the sensors in time as a recorded one is.
    fn truth_until(&mut self, time_ns: u64, writer: &mut FlightWriter) -> Result<(), BagError> {
        while let Some(pose) = self.mapping.truth_poses.get(self.next_truth_pose) {
            if pose.time_ns > time_ns {
                break;
            }
            let velocity = match self.next_truth_pose.checked_sub(1) {
                Some(i) => {
                    let before = self.mapping.truth_poses[i];
                    let dt = (pose.time_ns.saturating_sub(before.time_ns)) as f64 * 1e-9;
                    let v = |k: usize| {
                        if dt > 0.0 {
                            (pose.position[k] - before.position[k]) / dt
                        } else {
                            0.0
                        }
                    };
                    [v(0), v(1), v(2)]
                }
                None => [0.0; 3],
            };
            self.next_truth_pose += 1;
            self.write_truth(
                pose.time_ns,
                pose.position,
                pose.orientation,
                velocity,
                writer,
            )?;
        }
        Ok(())
    }

    fn finish(&mut self, writer: &mut FlightWriter) -> Result<(), BagError> {
        self.truth_until(u64::MAX, writer)?;
        if self.report.first_ns == u64::MAX {
            self.report.first_ns = 0;
        }
        Ok(())
    }

    /// Checks that `stamp` does not go back on its topic.
    fn stamp_forward(&mut self, role: Role, m: &BagMessageRef, stamp: u64) -> Result<(), BagError> {
        let last = &mut self.last_stamp[role as usize];
        if let Some(previous_ns) = *last {
            if stamp < previous_ns {
                return Err(BagError::StampBack {
                    topic: m.topic.to_string(),
                    index: m.index,
                    previous_ns,
                    got_ns: stamp,
                });
            }
        }
        *last = Some(stamp);
        self.report.first_ns = self.report.first_ns.min(stamp);
        self.report.last_ns = self.report.last_ns.max(stamp);
        Ok(())
    }

    fn cdr<'m, T: serde::Deserialize<'m>>(m: &BagMessageRef<'m>) -> Result<T, BagError> {
        decode(m.data).map_err(|error| BagError::Cdr {
            topic: m.topic.to_string(),
            index: m.index,
            error,
        })
    }

    fn field_error(m: &BagMessageRef, field: &'static str, reason: String) -> BagError {
        BagError::Field {
            topic: m.topic.to_string(),
            index: m.index,
            field,
            reason,
        }
    }

    fn point_cloud(
        &mut self,
        m: &BagMessageRef,
        writer: &mut FlightWriter,
    ) -> Result<(), BagError> {
        let cloud: PointCloud2<'_> = Self::cdr(m)?;
        let cloud_error = |error| BagError::Cloud {
            topic: m.topic.to_string(),
            index: m.index,
            error,
        };
        let layout = CloudLayout::of(
            &cloud,
            self.mapping.point_time,
            self.mapping.point_time_field.as_deref(),
        )
        .map_err(cloud_error)?;
        self.points.clear();
        let skips = layout
            .read_points(&cloud, &mut self.points)
            .map_err(cloud_error)?;
        let stamp = stamp_or(&cloud.header, m.log_time_ns);
        self.stamp_forward(Role::Lidar, m, stamp)?;
        self.note_skips(m, skips.non_finite, skips.non_finite_field, skips.bad_time);
        self.write_packets(stamp, writer)
    }

    fn custom_msg(&mut self, m: &BagMessageRef, writer: &mut FlightWriter) -> Result<(), BagError> {
        let msg: CustomMsg = Self::cdr(m)?;
        if msg.point_num as usize != msg.points.len() {
            return Err(Self::field_error(
                m,
                "point_num",
                format!(
                    "{} but the message has {} points",
                    msg.point_num,
                    msg.points.len()
                ),
            ));
        }
        self.points.clear();
        let (mut non_finite, mut field) = (0, None);
        for p in &msg.points {
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                non_finite += 1;
                field.get_or_insert(if !p.x.is_finite() {
                    "x"
                } else if !p.y.is_finite() {
                    "y"
                } else {
                    "z"
                });
                continue;
            }
            self.points.push(TimedPoint {
                time_ns: msg.timebase.saturating_add(u64::from(p.offset_time)),
                x: p.x,
                y: p.y,
                z: p.z,
                intensity: f32::from(p.reflectivity),
                tag: u32::from(p.tag),
            });
        }
        self.stamp_forward(Role::Lidar, m, msg.timebase)?;
        self.note_skips(m, non_finite, field, 0);
        self.write_packets(msg.timebase, writer)
    }

    /// Writes `self.points` as packets of at most [`PACKET_MAX_POINTS`], in time order. The
    /// first packet is at the message's stamp when no point is before it, so that a packet
    /// exported one to a message comes back as it was.
    fn write_packets(&mut self, stamp: u64, writer: &mut FlightWriter) -> Result<(), BagError> {
        self.report.lidar_messages += 1;
        if !self.points.is_sorted_by_key(|p| p.time_ns) {
            self.points.sort_by_key(|p| p.time_ns);
        }
        let mut start = 0;
        while start < self.points.len() {
            let first = self.points[start].time_ns;
            let packet_ns = if start == 0 && first >= stamp {
                stamp
            } else {
                first
            };
            let mut end = start;
            while end < self.points.len()
                && end - start < PACKET_MAX_POINTS
                && self.points[end].time_ns - packet_ns <= u64::from(u32::MAX)
            {
                end += 1;
            }
            // The packet buffer is not cleared: only its first `len` points are written.
            let Some(packet) = self.packet.view_mut::<LidarPacket>() else {
                break;
            };
            packet.trace.seq = self.seq[Role::Lidar as usize];
            packet.trace.origin_time_ns = packet_ns;
            packet.time_ns = packet_ns;
            packet.len = (end - start) as u32;
            for (slot, p) in packet.points.iter_mut().zip(&self.points[start..end]) {
                *slot = RawLidarPoint {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                    intensity: p.intensity,
                    offset_ns: (p.time_ns - packet_ns) as u32,
                    tag: p.tag,
                };
            }
            self.seq[Role::Lidar as usize] += 1;
            writer.write(&self.packet, 0)?;
            self.report.packets += 1;
            self.report.points += (end - start) as u64;
            start = end;
        }
        Ok(())
    }

    fn imu(&mut self, m: &BagMessageRef, writer: &mut FlightWriter) -> Result<(), BagError> {
        let msg: msgs::Imu = Self::cdr(m)?;
        let stamp = stamp_or(&msg.header, m.log_time_ns);
        let a = msg.linear_acceleration;
        let w = msg.angular_velocity;
        for (field, v) in [
            ("linear_acceleration", [a.x, a.y, a.z]),
            ("angular_velocity", [w.x, w.y, w.z]),
        ] {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(Self::field_error(
                    m,
                    field,
                    format!("{v:?} is not finite; sample skipped"),
                ));
            }
        }
        self.stamp_forward(Role::Imu, m, stamp)?;
        // A Livox IMU reports g; a sample at rest is 1 g either way, so the first sample's
        // magnitude tells the unit unless the mapping says it.
        let unit = *self.accel_unit.get_or_insert_with(|| {
            let norm = (a.x * a.x + a.y * a.y + a.z * a.z).sqrt();
            if norm < 3.0 {
                AccelUnit::StandardGravity
            } else {
                AccelUnit::MetersPerSecond2
            }
        });
        self.buf.fill(MessageKind::RawImu, &[]);
        if let Some(imu) = self.buf.view_mut::<RawImu>() {
            imu.trace.seq = self.seq[Role::Imu as usize];
            imu.trace.origin_time_ns = stamp;
            imu.time_ns = stamp;
            imu.accel = [a.x, a.y, a.z];
            imu.gyro = [w.x, w.y, w.z];
            imu.accel_unit = unit as u32;
            imu.gyro_unit = GyroUnit::RadiansPerSecond as u32;
        }
        self.seq[Role::Imu as usize] += 1;
        writer.write(&self.buf, 0)?;
        self.report.imu += 1;
        if self.report.rotor_topic.is_none() {
            let angle = self.rotor_angle;
            self.write_encoder(stamp, angle, writer)?;
        }
        Ok(())
    }

    fn rotor(&mut self, m: &BagMessageRef, writer: &mut FlightWriter) -> Result<(), BagError> {
        let msg: JointState = Self::cdr(m)?;
        let joint = match self.rotor_joint {
            Some(j) => j,
            None => {
                let j = match &self.mapping.rotor_joint {
                    Some(name) => msg.name.iter().position(|n| n == name).ok_or_else(|| {
                        Self::field_error(
                            m,
                            "name",
                            format!("no joint {name:?} (the message has {:?})", msg.name),
                        )
                    })?,
                    None if msg.position.len() == 1 => 0,
                    None => {
                        return Err(Self::field_error(
                            m,
                            "name",
                            format!(
                                "{} joints {:?}: name the rotor's with --rotor-joint",
                                msg.position.len(),
                                msg.name
                            ),
                        ))
                    }
                };
                self.rotor_joint = Some(j);
                j
            }
        };
        let angle = *msg.position.get(joint).ok_or_else(|| {
            Self::field_error(
                m,
                "position",
                format!(
                    "has {} entries, the rotor is joint {joint}",
                    msg.position.len()
                ),
            )
        })?;
        if !angle.is_finite() {
            return Err(Self::field_error(
                m,
                "position",
                format!("{angle} is not an angle"),
            ));
        }
        let stamp = stamp_or(&msg.header, m.log_time_ns);
        self.stamp_forward(Role::Rotor, m, stamp)?;
        self.rotor_angle = angle;
        self.rotor_speed = msg
            .velocity
            .get(joint)
            .copied()
            .filter(|v| v.is_finite())
            .unwrap_or(0.0);
        self.write_encoder(stamp, angle, writer)
    }

    fn write_encoder(
        &mut self,
        stamp: u64,
        angle: f64,
        writer: &mut FlightWriter,
    ) -> Result<(), BagError> {
        let turns = (angle / TAU).rem_euclid(1.0);
        let ticks = ((turns * f64::from(IMPORT_TICKS_PER_REV)).round() as u64
            % u64::from(IMPORT_TICKS_PER_REV)) as u32;
        self.buf.fill(MessageKind::RawEncoder, &[]);
        if let Some(encoder) = self.buf.view_mut::<RawEncoder>() {
            encoder.trace.seq = self.seq[Role::Rotor as usize];
            encoder.trace.origin_time_ns = stamp;
            encoder.time_ns = stamp;
            encoder.ticks = ticks;
            encoder.ticks_per_rev = IMPORT_TICKS_PER_REV;
        }
        self.seq[Role::Rotor as usize] += 1;
        writer.write(&self.buf, 0)?;
        self.report.encoder += 1;
        Ok(())
    }

    fn truth(&mut self, m: &BagMessageRef, writer: &mut FlightWriter) -> Result<(), BagError> {
        let msg: Odometry = Self::cdr(m)?;
        let stamp = stamp_or(&msg.header, m.log_time_ns);
        let p = msg.pose.pose.position;
        let q = msg.pose.pose.orientation;
        let position = [p.x, p.y, p.z];
        let orientation = [q.x, q.y, q.z, q.w];
        if !position.iter().chain(&orientation).all(|c| c.is_finite()) {
            return Err(Self::field_error(
                m,
                "pose",
                "is not finite; pose skipped".into(),
            ));
        }
        self.stamp_forward(Role::Truth, m, stamp)?;
        let rotation = glam::DQuat::from_xyzw(q.x, q.y, q.z, q.w).normalize();
        let v = msg.twist.twist.linear;
        // Odometry's twist is in the child (body) frame; the truth's velocity is the world's.
        let velocity = rotation * glam::DVec3::new(v.x, v.y, v.z);
        self.write_truth(stamp, position, orientation, velocity.to_array(), writer)
    }

    fn write_truth(
        &mut self,
        time_ns: u64,
        position: [f64; 3],
        orientation: [f64; 4],
        velocity: [f64; 3],
        writer: &mut FlightWriter,
    ) -> Result<(), BagError> {
        self.buf.fill(MessageKind::GroundTruth, &[]);
        if let Some(truth) = self.buf.view_mut::<GroundTruth>() {
            truth.trace.seq = self.seq[Role::Truth as usize];
            truth.trace.origin_time_ns = time_ns;
            truth.time_ns = time_ns;
            truth.position = position;
            truth.orientation = orientation;
            truth.velocity = velocity;
            truth.rotor_angle = self.rotor_angle;
            truth.rotor_speed = self.rotor_speed;
        }
        self.seq[Role::Truth as usize] += 1;
        writer.write(&self.buf, 0)?;
        self.report.truth += 1;
        Ok(())
    }

    fn note_skips(
        &mut self,
        m: &BagMessageRef,
        non_finite: usize,
        field: Option<&'static str>,
        bad_time: usize,
    ) {
        if non_finite > 0 {
            let e = Self::field_error(
                m,
                field.unwrap_or("x"),
                format!("{non_finite} point(s) NaN or infinite; those points skipped"),
            );
            self.report.problem("non-finite points", &e);
        }
        if bad_time > 0 {
            let e = Self::field_error(
                m,
                "time",
                format!("{bad_time} point(s) with a time that is not one (NaN or before the epoch); those points skipped"),
            );
            self.report.problem("bad point times", &e);
        }
    }
}

/// The header's stamp, or the log time when the stamp is zero (a driver that leaves it).
fn stamp_or(header: &Header, log_time_ns: u64) -> u64 {
    match header.stamp.to_ns() {
        Some(0) | None => log_time_ns,
        Some(ns) => ns,
    }
}

fn problem_kind(error: &BagError) -> &'static str {
    match error {
        BagError::Cdr { .. } => "undecodable messages",
        BagError::Cloud { .. } => "refused point clouds",
        BagError::StampBack { .. } => "stamps going back",
        BagError::Field { .. } => "bad fields",
        _ => "other",
    }
}
