use core::mem::{align_of, offset_of, size_of};

use super::*;

fn zeroed_boxed<T: bytemuck::Zeroable>() -> Box<T> {
    bytemuck::zeroed_box::<T>()
}

#[test]
fn sizes_are_the_documented_capacities() {
    assert_eq!(size_of::<Trace>(), 80);
    assert_eq!(size_of::<RawLidarPoint>(), 24);
    assert_eq!(size_of::<ScanPoint>(), 24);
    assert_eq!(size_of::<LidarPacket>(), 80 + 16 + 24 * PACKET_MAX_POINTS);
    assert_eq!(size_of::<LidarScan>(), 80 + 16 + 32 + 24 * SCAN_MAX_POINTS);
    assert_eq!(
        size_of::<Panorama>(),
        80 + 8
            + 56
            + 16 * PANORAMA_HI_WIDTH * PANORAMA_HI_HEIGHT
            + 4 * PANORAMA_LO_WIDTH * PANORAMA_LO_HEIGHT
    );
    assert_eq!(
        size_of::<UncertaintyProfile>(),
        80 + 32 + 8 * UNCERTAINTY_MAX_SAMPLES
    );
    assert_eq!(size_of::<Odometry>(), 80 + 8 + 8 * (3 + 4 + 3 + 36) + 8);
}

#[test]
fn every_message_starts_with_its_trace_and_is_8_aligned() {
    for kind in ALL_TOPICS {
        assert_eq!(kind.align(), 8, "{kind:?}");
        assert_eq!(kind.size() % 8, 0, "{kind:?}");
    }
    assert_eq!(offset_of!(LidarScan, trace), 0);
    assert_eq!(offset_of!(LidarPacket, trace), 0);
    assert_eq!(offset_of!(Panorama, trace), 0);
    assert_eq!(offset_of!(ServiceStatus, trace), 0);
    assert_eq!(align_of::<Trace>(), 8);
}

#[test]
fn topics_and_type_names_are_unique_and_round_trip() {
    for a in ALL_TOPICS {
        assert_eq!(MessageKind::from_topic(a.topic()), Some(a));
        assert_eq!(MessageKind::from_type_name(a.type_name()), Some(a));
        for b in ALL_TOPICS {
            if a != b {
                assert_ne!(a.topic(), b.topic());
                assert_ne!(a.type_name(), b.type_name());
            }
        }
    }
    assert_eq!(LidarScan::TYPE_NAME, "aeos.LidarScan");
    assert_eq!(MessageKind::from_topic("no/such/topic"), None);
}

#[test]
fn zeroed_messages_are_empty_and_all_zero_bytes() {
    let scan = zeroed_boxed::<LidarScan>();
    assert_eq!(scan.len, 0);
    assert!(scan.points().is_empty());
    assert!(bytemuck::bytes_of(&*scan).iter().all(|&b| b == 0));
    assert_eq!(scan.trace().stamp_of(Stage::Source), None);
    let pano = zeroed_boxed::<Panorama>();
    assert!(pano.depth_hi.iter().all(|&d| d == 0.0));
}

#[test]
fn byte_round_trip_keeps_every_field() {
    let mut scan = zeroed_boxed::<LidarScan>();
    scan.trace.origin_time_ns = 1_700_000_000_123_456_789;
    scan.trace.seq = 42;
    scan.trace.stamp(Stage::Ingest, 99);
    scan.start_time_ns = 10;
    scan.end_time_ns = 100_000_010;
    scan.len = 3;
    for (i, p) in scan.points.iter_mut().take(3).enumerate() {
        *p = ScanPoint {
            x: i as f32,
            y: -1.5,
            z: f32::MAX,
            intensity: 0.25,
            offset_ns: 7 * i as u32,
            rotor_angle: 6.25,
        };
    }
    let bytes = bytemuck::bytes_of(&*scan).to_vec();
    let back: LidarScan = bytemuck::pod_read_unaligned(&bytes);
    assert_eq!(back, *scan);
    assert_eq!(MessageKind::trace_of(&bytes), Some(scan.trace));
    assert_eq!(back.trace.stamp_of(Stage::Ingest), Some(99));
}

#[test]
fn used_len_ends_after_the_last_point() {
    let mut scan = zeroed_boxed::<LidarScan>();
    scan.len = 10;
    let used = scan.used_len();
    assert_eq!(
        used,
        offset_of!(LidarScan, points) + 10 * size_of::<ScanPoint>()
    );
    assert_eq!(
        MessageKind::LidarScan.used_len_of(scan.as_bytes()),
        Some(used)
    );
    scan.len = u32::MAX;
    assert_eq!(scan.used_len(), size_of::<LidarScan>());
    let imu = RawImu::zeroed();
    assert_eq!(imu.used_len(), size_of::<RawImu>());
    assert_eq!(MessageKind::RawImu.used_len_of(&[0u8; 3]), None);
}

#[test]
fn service_names_are_cut_on_char_boundaries() {
    assert_eq!(ServiceName32::new("ingest").as_str(), "ingest");
    let long = "é".repeat(40);
    let cut = ServiceName32::new(&long);
    assert_eq!(cut.as_str().len(), 32);
    assert!(cut.as_str().chars().all(|c| c == 'é'));
}

use bytemuck::Zeroable;
