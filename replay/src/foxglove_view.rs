//! Foxglove messages for viewing what a raw message holds.

use aeos_types::{
    Encoder, GroundTruth, LidarPacket, LidarScan, MessageKind, MotorCommand, Odometry, Panorama,
    RegisteredScan, UncertaintyProfile, PANORAMA_HI_HEIGHT, PANORAMA_HI_WIDTH, PANORAMA_LO_HEIGHT,
    PANORAMA_LO_WIDTH,
};
use foxglove::bytes::Bytes;
use foxglove::messages::packed_element_field::NumericType;
use foxglove::messages::{
    FrameTransform, PackedElementField, PointCloud, Pose, PoseInFrame, Quaternion, RawImage,
    Timestamp, Vector3,
};
use foxglove::{Encode, Schema};

use crate::format::VIEW_PREFIX;
use crate::message_buf::MessageBuf;

/// One encoded viewing message.
pub struct View {
    pub topic: String,
    pub schema: Schema,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// The viewing messages of a raw message (none for kinds without a Foxglove form).
pub fn views_of(message: &MessageBuf) -> Vec<View> {
    let kind = message.kind();
    let topic = |suffix: &str| format!("{VIEW_PREFIX}{}{suffix}", kind.topic());
    let mut views = Vec::new();
    match kind {
        MessageKind::LidarScan => {
            if let Some(scan) = message.view::<LidarScan>() {
                let fields = sensor_point_fields(("rotor_angle", NumericType::Float32));
                let data = bytemuck::cast_slice(scan.points()).to_vec();
                push(
                    &mut views,
                    topic(""),
                    &cloud(scan.end_time_ns, "lidar", 24, &fields, data),
                );
            }
        }
        MessageKind::LidarPacket => {
            if let Some(packet) = message.view::<LidarPacket>() {
                let fields = sensor_point_fields(("tag", NumericType::Uint32));
                let data = bytemuck::cast_slice(packet.points()).to_vec();
                push(
                    &mut views,
                    topic(""),
                    &cloud(packet.time_ns, "lidar", 24, &fields, data),
                );
            }
        }
        MessageKind::RegisteredScan => {
            if let Some(scan) = message.view::<RegisteredScan>() {
                let fields = &sensor_point_fields(("", NumericType::Unknown))[..4];
                let data = bytemuck::cast_slice(scan.points()).to_vec();
                push(
                    &mut views,
                    topic(""),
                    &cloud(scan.time_ns, "world", 16, fields, data),
                );
            }
        }
        MessageKind::Panorama => {
            if let Some(pano) = message.view::<Panorama>() {
                let hi = depth_image(
                    pano.time_ns,
                    &pano.depth_hi,
                    PANORAMA_HI_WIDTH,
                    PANORAMA_HI_HEIGHT,
                );
                push(&mut views, topic(""), &hi);
                let lo = depth_image(
                    pano.time_ns,
                    &pano.depth_lo,
                    PANORAMA_LO_WIDTH,
                    PANORAMA_LO_HEIGHT,
                );
                push(&mut views, topic("/lo"), &lo);
            }
        }
        MessageKind::Odometry | MessageKind::GroundTruth => {
            let pose = match (message.view::<Odometry>(), message.view::<GroundTruth>()) {
                (Some(o), _) => Some((o.time_ns, o.position, o.orientation, "body")),
                (_, Some(g)) => Some((g.time_ns, g.position, g.orientation, "body_truth")),
                _ => None,
            };
            if let Some((time_ns, [px, py, pz], [qx, qy, qz, qw], child)) = pose {
                let pose = PoseInFrame {
                    timestamp: Some(timestamp(time_ns)),
                    frame_id: "world".to_string(),
                    pose: Some(Pose {
                        position: Some(Vector3 {
                            x: px,
                            y: py,
                            z: pz,
                        }),
                        orientation: Some(Quaternion {
                            x: qx,
                            y: qy,
                            z: qz,
                            w: qw,
                        }),
                    }),
                };
                push(&mut views, topic(""), &pose);
                let transform = FrameTransform {
                    timestamp: Some(timestamp(time_ns)),
                    parent_frame_id: "world".to_string(),
                    child_frame_id: child.to_string(),
                    translation: Some(Vector3 {
                        x: px,
                        y: py,
                        z: pz,
                    }),
                    rotation: Some(Quaternion {
                        x: qx,
                        y: qy,
                        z: qz,
                        w: qw,
                    }),
                };
                push(&mut views, "foxglove/tf".to_string(), &transform);
            }
        }
        MessageKind::Encoder => {
            if let Some(e) = message.view::<Encoder>() {
                let body = format!(
                    r#"{{"timestamp":{},"angle_rad":{},"velocity_rad_s":{}}}"#,
                    json_time(e.time_ns),
                    json_number(e.angle),
                    json_number(e.velocity)
                );
                push_json(&mut views, topic(""), "aeos.RotorState", ROTOR_SCHEMA, body);
            }
        }
        MessageKind::MotorCommand => {
            if let Some(c) = message.view::<MotorCommand>() {
                let body = format!(
                    r#"{{"timestamp":{},"angular_velocity_rad_s":{},"policy":{}}}"#,
                    json_time(c.time_ns),
                    json_number(c.angular_velocity),
                    c.policy
                );
                push_json(
                    &mut views,
                    topic(""),
                    "aeos.MotorCommand",
                    COMMAND_SCHEMA,
                    body,
                );
            }
        }
        MessageKind::UncertaintyProfile => {
            if let Some(u) = message.view::<UncertaintyProfile>() {
                let values: Vec<String> = u.values[..(u.len as usize).min(u.values.len())]
                    .iter()
                    .map(|&v| json_number(v))
                    .collect();
                let body = format!(
                    r#"{{"timestamp":{},"theta0_rad":{},"delta_theta_rad":{},"values":[{}]}}"#,
                    json_time(u.time_ns),
                    json_number(u.theta0),
                    json_number(u.delta_theta),
                    values.join(",")
                );
                push_json(
                    &mut views,
                    topic(""),
                    "aeos.UncertaintyProfile",
                    UNCERTAINTY_SCHEMA,
                    body,
                );
            }
        }
        _ => {}
    }
    views
}

const TIME_SCHEMA: &str = r#""timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}}"#;
const ROTOR_SCHEMA: &str = r#""angle_rad":{"type":"number","description":"rotor angle, unwrapped"},"velocity_rad_s":{"type":"number"}"#;
const COMMAND_SCHEMA: &str = r#""angular_velocity_rad_s":{"type":"number","description":"the commanded rotor speed"},"policy":{"type":"integer","description":"0 fixed-slow, 1 fixed-fast, 2 random, 3 mpc, 4 nn-only, 5 aeos"}"#;
const UNCERTAINTY_SCHEMA: &str = r#""theta0_rad":{"type":"number"},"delta_theta_rad":{"type":"number"},"values":{"type":"array","items":{"type":"number"},"description":"U(theta0 + s delta_theta)"}"#;

/// A JSON viewing message (Foxglove plots any numeric field of it).
fn push_json(views: &mut Vec<View>, topic: String, name: &str, properties: &str, body: String) {
    let schema = format!(r#"{{"type":"object","properties":{{{TIME_SCHEMA},{properties}}}}}"#);
    views.push(View {
        topic,
        schema: Schema::new(name, "jsonschema", schema.into_bytes()),
        encoding: "json".to_string(),
        data: body.into_bytes(),
    });
}

fn json_time(time_ns: u64) -> String {
    format!(
        r#"{{"sec":{},"nsec":{}}}"#,
        time_ns / 1_000_000_000,
        time_ns % 1_000_000_000
    )
}

/// A number as JSON has it: NaN and infinities (which JSON lacks) as null.
fn json_number(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        "null".to_string()
    }
}

/// The fields of a 24-byte sensor point: x y z intensity (f32), offset_ns (u32), and a last
/// 4-byte field of its own.
fn sensor_point_fields(last: (&'static str, NumericType)) -> [(&'static str, u32, NumericType); 6] {
    [
        ("x", 0, NumericType::Float32),
        ("y", 4, NumericType::Float32),
        ("z", 8, NumericType::Float32),
        ("intensity", 12, NumericType::Float32),
        ("offset_ns", 16, NumericType::Uint32),
        (last.0, 20, last.1),
    ]
}

fn push<M: Encode>(views: &mut Vec<View>, topic: String, message: &M) {
    let Some(schema) = M::get_schema() else {
        return;
    };
    let mut data = Vec::with_capacity(message.encoded_len().unwrap_or(1024));
    if let Err(e) = message.encode(&mut data) {
        tracing::warn!("cannot encode {topic} as {}: {e}", schema.name);
        return;
    }
    views.push(View {
        topic,
        schema,
        encoding: M::get_message_encoding(),
        data,
    });
}

fn timestamp(time_ns: u64) -> Timestamp {
    let sec = (time_ns / 1_000_000_000).min(u32::MAX as u64) as u32;
    Timestamp::new(sec, (time_ns % 1_000_000_000) as u32)
}

fn cloud(
    time_ns: u64,
    frame: &str,
    stride: u32,
    fields: &[(&str, u32, NumericType)],
    data: Vec<u8>,
) -> PointCloud {
    PointCloud {
        timestamp: Some(timestamp(time_ns)),
        frame_id: frame.to_string(),
        pose: Some(Pose {
            position: Some(Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            }),
            orientation: Some(Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            }),
        }),
        point_stride: stride,
        fields: fields
            .iter()
            .map(|&(name, offset, ty)| PackedElementField {
                name: name.to_string(),
                offset,
                r#type: ty as i32,
            })
            .collect(),
        data: Bytes::from(data),
    }
}

fn depth_image(time_ns: u64, depth: &[f32], width: usize, height: usize) -> RawImage {
    RawImage {
        timestamp: Some(timestamp(time_ns)),
        frame_id: "body".to_string(),
        width: width as u32,
        height: height as u32,
        encoding: "32FC1".to_string(),
        step: (width * 4) as u32,
        data: Bytes::from(bytemuck::cast_slice(depth).to_vec()),
    }
}
