//! Bad ROS 2 bags are refused with an error that names the topic, the message index and the
//! field, and the rest of the bag is still imported where that makes sense.

use std::collections::BTreeMap;
use std::path::Path;

use aeos_replay::ros2::cdr::encode_into;
use aeos_replay::ros2::msgs::{
    Header, Imu, PointCloud2, PointField, Quaternion, Time, Vector3, IMU, POINT_CLOUD2,
};
use aeos_replay::ros2::{import_bag, Bag, BagError, ImportReport, TopicMapping};
use aeos_replay::FlightLog;
use aeos_types::{MessageKind, SensorModel};

const CLOUD_TOPIC: &str = "/os_cloud_node/points";
const IMU_TOPIC: &str = "/imu";

struct Message {
    topic: &'static str,
    msgtype: &'static str,
    time_ns: u64,
    cdr: Vec<u8>,
}

fn write_bag(path: &Path, messages: &[Message]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .create(file)
        .unwrap();
    let mut channels = BTreeMap::new();
    for (i, m) in messages.iter().enumerate() {
        let channel = *channels.entry(m.topic).or_insert_with(|| {
            let schema = writer.add_schema(m.msgtype, "ros2msg", b"").unwrap();
            writer
                .add_channel(schema, m.topic, "cdr", &BTreeMap::new())
                .unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: m.time_ns,
            publish_time: m.time_ns,
        };
        writer.write_to_known_channel(&header, &m.cdr).unwrap();
    }
    writer.finish().unwrap();
}

fn header(time_ns: u64) -> Header {
    Header {
        stamp: Time::from_ns(time_ns),
        frame_id: "sensor".into(),
    }
}

fn field(name: &str, offset: u32, datatype: u8) -> PointField {
    PointField {
        name: name.into(),
        offset,
        datatype,
        count: 1,
    }
}

/// An Ouster-like cloud of `n` points: x, y, z float32, t uint32 ns after the stamp; a
/// cloud whose first y is `first_y`.
fn cloud_bytes(
    time_ns: u64,
    n: usize,
    first_y: f32,
    edit: impl FnOnce(&mut PointCloud2<'_>),
) -> Vec<u8> {
    let mut data = Vec::new();
    for i in 0..n {
        for v in [1.0f32 + i as f32, if i == 0 { first_y } else { 2.0 }, 3.0] {
            data.extend_from_slice(&v.to_le_bytes());
        }
        data.extend_from_slice(&(i as u32 * 1000).to_le_bytes());
    }
    let mut cloud = PointCloud2 {
        header: header(time_ns),
        height: 1,
        width: n as u32,
        fields: vec![
            field("x", 0, 7),
            field("y", 4, 7),
            field("z", 8, 7),
            field("t", 12, 6),
        ],
        is_bigendian: false,
        point_step: 16,
        row_step: 16 * n as u32,
        data: &data,
        is_dense: true,
    };
    edit(&mut cloud);
    let mut out = Vec::new();
    encode_into(&cloud, &mut out).unwrap();
    out
}

fn imu_bytes(time_ns: u64) -> Vec<u8> {
    let imu = Imu {
        header: header(time_ns),
        orientation: Quaternion::default(),
        orientation_covariance: [0.0; 9],
        angular_velocity: Vector3::default(),
        angular_velocity_covariance: [0.0; 9],
        linear_acceleration: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 9.81,
        },
        linear_acceleration_covariance: [0.0; 9],
    };
    let mut out = Vec::new();
    encode_into(&imu, &mut out).unwrap();
    out
}

/// Five clouds at 10 Hz (cloud `bad` edited) and 50 IMU samples at 100 Hz.
fn flight(bad: usize, edit: impl FnOnce(&mut PointCloud2<'_>)) -> Vec<Message> {
    flight_with_first_y(bad, 2.0, edit)
}

fn flight_with_first_y(
    bad: usize,
    first_y: f32,
    edit: impl FnOnce(&mut PointCloud2<'_>),
) -> Vec<Message> {
    let mut edit = Some(edit);
    let mut messages = Vec::new();
    for k in 0..50u64 {
        let t = 1_000_000_000 + k * 10_000_000;
        messages.push(Message {
            topic: IMU_TOPIC,
            msgtype: IMU,
            time_ns: t,
            cdr: imu_bytes(t),
        });
        if k % 10 == 0 {
            let index = (k / 10) as usize;
            let cdr = match (index == bad).then(|| edit.take()).flatten() {
                Some(e) => cloud_bytes(t, 100, first_y, e),
                None => cloud_bytes(t, 100, 2.0, |_| {}),
            };
            messages.push(Message {
                topic: CLOUD_TOPIC,
                msgtype: POINT_CLOUD2,
                time_ns: t,
                cdr,
            });
        }
    }
    messages
}

fn import(messages: &[Message]) -> (Result<ImportReport, BagError>, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let bag_path = dir.path().join("bag.mcap");
    write_bag(&bag_path, messages);
    let bag = Bag::open(&bag_path).unwrap();
    let out = dir.path().join("flight.mcap");
    let report = import_bag(
        &bag,
        &TopicMapping::default(),
        &SensorModel::mid360_tilted(),
        &out,
    );
    (report, dir)
}

fn packets_in(dir: &tempfile::TempDir) -> usize {
    let log = FlightLog::open(&dir.path().join("flight.mcap")).unwrap();
    log.raw_records(Some(&[MessageKind::LidarPacket])).count()
}

/// The one problem of the report: its kind, count and first message.
fn only_problem(report: &ImportReport) -> (&'static str, u64, String) {
    assert_eq!(report.problems.len(), 1, "{:?}", report.problems);
    let (kind, (count, first)) = report.problems.iter().next().unwrap();
    (kind, *count, first.clone())
}

#[test]
fn a_clean_bag_imports_whole() {
    let (report, dir) = import(&flight(99, |_| {}));
    let report = report.unwrap();
    assert!(report.problems.is_empty(), "{:?}", report.problems);
    assert_eq!(
        (report.lidar_messages, report.points, report.imu),
        (5, 500, 50)
    );
    assert_eq!(
        report.encoder, 50,
        "a fixed LiDAR gets one rotor sample per IMU sample"
    );
    assert_eq!(packets_in(&dir), 5);
}

type CloudEdit = dyn FnOnce(&mut PointCloud2<'_>);

#[test]
fn each_bad_cloud_is_refused_by_topic_index_and_field_and_the_rest_imported() {
    let cases: [(&str, Box<CloudEdit>); 5] = [
        (
            "no field \"z\"",
            Box::new(|c| c.fields.retain(|f| f.name != "z")),
        ),
        (
            "no time field",
            Box::new(|c| c.fields.retain(|f| f.name != "t")),
        ),
        (
            "field \"t\" ends at byte 16, past point_step 12",
            Box::new(|c| {
                c.point_step = 12;
                c.row_step = 12 * c.width;
            }),
        ),
        ("is_bigendian", Box::new(|c| c.is_bigendian = true)),
        (
            "less than row_step 3200 x height 1",
            Box::new(|c| c.row_step = 3200),
        ),
    ];
    for (said, edit) in cases {
        let (report, dir) = import(&flight(2, edit));
        let report = report.unwrap();
        let (kind, count, first) = only_problem(&report);
        assert_eq!((kind, count), ("refused point clouds", 1), "{first}");
        assert!(
            first.contains(&format!("topic \"{CLOUD_TOPIC}\" message 2")),
            "{first}"
        );
        assert!(first.contains(said), "{first}");
        assert_eq!(packets_in(&dir), 4, "{first}");
        assert_eq!(report.imu, 50);
    }
}

#[test]
fn nan_points_are_skipped_and_counted_with_their_field() {
    let (report, dir) = import(&flight_with_first_y(1, f32::NAN, |_| {}));
    let report = report.unwrap();
    let (kind, count, first) = only_problem(&report);
    assert_eq!((kind, count), ("non-finite points", 1));
    assert!(
        first.contains("message 1: field y: 1 point(s) NaN"),
        "{first}"
    );
    assert_eq!(report.points, 499);
    assert_eq!(packets_in(&dir), 5);
}

#[test]
fn imu_stamps_going_back_are_skipped_by_index() {
    let mut messages = flight(99, |_| {});
    let late = messages
        .iter()
        .position(|m| m.topic == IMU_TOPIC && m.time_ns == 1_200_000_000)
        .unwrap();
    messages[late].cdr = imu_bytes(1_100_000_000);
    let (report, _dir) = import(&messages);
    let report = report.unwrap();
    let (kind, count, first) = only_problem(&report);
    assert_eq!((kind, count), ("stamps going back", 1));
    assert!(
        first.contains(&format!("topic \"{IMU_TOPIC}\" message 20")),
        "{first}"
    );
    assert_eq!(report.imu, 49);
}

#[test]
fn a_message_cut_short_is_named_and_skipped() {
    let mut messages = flight(99, |_| {});
    let cloud = messages
        .iter()
        .position(|m| m.topic == CLOUD_TOPIC)
        .unwrap();
    messages[cloud].cdr.truncate(40);
    let (report, _dir) = import(&messages);
    let report = report.unwrap();
    let (kind, _, first) = only_problem(&report);
    assert_eq!(kind, "undecodable messages");
    assert!(
        first.contains(&format!("topic \"{CLOUD_TOPIC}\" message 0")),
        "{first}"
    );
    assert_eq!(report.lidar_messages, 4);
}

#[test]
fn an_unknown_type_and_a_missing_lidar_say_what_the_bag_has() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bag.mcap");
    let mut messages = flight(99, |_| {});
    messages.retain(|m| m.topic == IMU_TOPIC);
    messages.push(Message {
        topic: "/chatter",
        msgtype: "std_msgs/msg/String",
        time_ns: 1_000_000_000,
        cdr: vec![0, 1, 0, 0, 1, 0, 0, 0, 0],
    });
    write_bag(&path, &messages);
    let bag = Bag::open(&path).unwrap();
    let out = dir.path().join("flight.mcap");
    let sensor = SensorModel::mid360_tilted();
    let error = import_bag(&bag, &TopicMapping::default(), &sensor, &out)
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("no topic of type sensor_msgs/msg/PointCloud2"),
        "{error}"
    );
    assert!(error.contains("/chatter (std_msgs/msg/String)"), "{error}");
    let mapping = TopicMapping {
        lidar: Some("/chatter".into()),
        ..TopicMapping::default()
    };
    let error = import_bag(&bag, &mapping, &sensor, &out)
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("\"/chatter\" has type \"std_msgs/msg/String\""),
        "{error}"
    );
    assert!(error.contains("/imu (sensor_msgs/msg/Imu)"), "{error}");
}

#[test]
fn a_truncated_bag_imports_what_comes_before_the_damage() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole.mcap");
    write_bag(&whole, &flight(99, |_| {}));
    let bytes = std::fs::read(&whole).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let bag = Bag::open(&cut).unwrap();
    let out = dir.path().join("flight.mcap");
    let report = import_bag(
        &bag,
        &TopicMapping::default(),
        &SensorModel::mid360_tilted(),
        &out,
    )
    .unwrap();
    let ended = report.ended_by.clone().expect("the damage is reported");
    assert!(
        ended.contains("truncated") || ended.contains("corrupt"),
        "{ended}"
    );
    // What was read is written and readable.
    let log = FlightLog::open(&out).unwrap();
    assert!(log.summary().errors.is_empty());
    assert_eq!(log.summary().topics["sensor/imu"].messages, report.imu);
}

#[test]
fn a_bag_directory_without_metadata_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    write_bag(&dir.path().join("bag_0.mcap"), &flight(99, |_| {}));
    let error = Bag::open(dir.path()).err().expect("refused").to_string();
    assert!(error.contains("needs its metadata.yaml"), "{error}");
    std::fs::write(dir.path().join("x.db3"), b"").unwrap();
    let error = Bag::open(&dir.path().join("x.db3"))
        .err()
        .expect("refused")
        .to_string();
    assert!(error.contains("SQLite3"), "{error}");
}
