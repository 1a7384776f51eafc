//! The driver's decoder against the packetizer, and against every kind of bad datagram.

use aeos_livox::decoder::Stream;
use aeos_livox::header::{DataType, TimestampType, HEADER_LEN};
use aeos_livox::{Mid360Decoder, Mid360Packetizer, PacketFault};
use aeos_types::{LidarPacket, RawImu, RawLidarPoint};
use proptest::prelude::*;

fn scan_packet(points: usize, period_ns: f64) -> Box<LidarPacket> {
    let mut packet: Box<LidarPacket> = bytemuck::zeroed_box();
    packet.time_ns = 1_000_000_123;
    packet.len = points as u32;
    for (i, p) in packet.points[..points].iter_mut().enumerate() {
        let a = i as f32 * 0.01;
        *p = RawLidarPoint {
            x: 10.0 * a.cos(),
            y: 10.0 * a.sin(),
            z: -1.2345 + 0.001 * i as f32,
            intensity: if i % 7 == 0 { 0.0 } else { 100.0 },
            offset_ns: (i as f64 * period_ns) as u32,
            tag: (i % 3) as u32,
        };
    }
    packet
}

fn datagrams(packetizer: &mut Mid360Packetizer, packet: &LidarPacket) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    packetizer
        .points(packet, |d| {
            out.push(d.to_vec());
            Ok::<_, ()>(())
        })
        .unwrap();
    out
}

/// Decodes every datagram into one packet's worth of points, with their absolute times.
fn decode_all(decoder: &mut Mid360Decoder, datagrams: &[Vec<u8>]) -> Vec<(u64, RawLidarPoint)> {
    let mut out: Box<LidarPacket> = bytemuck::zeroed_box();
    let mut points = Vec::new();
    for d in datagrams {
        if decoder.decode_points(d, &mut out).is_ok() {
            points.extend(
                out.points()
                    .iter()
                    .map(|p| (out.time_ns + u64::from(p.offset_ns), *p)),
            );
        }
    }
    points
}

#[test]
fn a_scan_comes_back_through_both_data_types() {
    for (data_type, unit, period) in [
        (DataType::CartesianHigh, 1e-3, 5000.0),
        (DataType::CartesianLow, 1e-2, 5000.0),
        (DataType::CartesianHigh, 1e-3, 1e9 / 240_000.0),
    ] {
        let packet = scan_packet(2000, period);
        let mut packetizer = Mid360Packetizer::new(data_type, TimestampType::Ptp);
        let grams = datagrams(&mut packetizer, &packet);
        assert_eq!(grams.len(), 21, "2000 points in datagrams of 96");
        assert_eq!(grams[0].len(), HEADER_LEN + 96 * data_type.item_len());
        let mut decoder = Mid360Decoder::new(true, 3);
        let back = decode_all(&mut decoder, &grams);
        assert_eq!(back.len(), 2000);
        assert_eq!(decoder.counters().skipped_total(), 0);
        assert_eq!(decoder.timestamp_type(), Some(TimestampType::Ptp));
        let mut worst_time = 0i64;
        for ((t, p), q) in back.iter().zip(packet.points()) {
            let truth = packet.time_ns + u64::from(q.offset_ns);
            worst_time = worst_time.max((*t as i64 - truth as i64).abs());
            for (a, b) in [(p.x, q.x), (p.y, q.y), (p.z, q.z)] {
                assert!(f64::from((a - b).abs()) <= unit / 2.0 + 1e-5, "{a} vs {b}");
            }
            assert_eq!((p.intensity, p.tag), (q.intensity, q.tag));
        }
        // Evenly spaced points keep their times; 240 kHz spacing is 4166.67 ns, which
        // the protocol's whole-nanosecond interval rounds down.
        let bound = if period == 5000.0 { 0 } else { 96 };
        assert!(
            worst_time <= bound,
            "{data_type:?}: point times off by {worst_time} ns"
        );
    }
}

#[test]
fn imu_samples_come_back_in_g() {
    let mut packetizer = Mid360Packetizer::new(DataType::CartesianHigh, TimestampType::NoSync);
    let mut sample: RawImu = bytemuck::Zeroable::zeroed();
    sample.time_ns = 77;
    sample.accel = [0.1, -0.2, 9.80665];
    sample.gyro = [0.01, 0.02, -0.5];
    let mut gram = Vec::new();
    packetizer
        .imu(&sample, |d| {
            gram = d.to_vec();
            Ok::<_, ()>(())
        })
        .unwrap();
    let mut decoder = Mid360Decoder::new(true, 0);
    let mut back: RawImu = bytemuck::Zeroable::zeroed();
    decoder.decode_imu(&gram, &mut back).unwrap();
    assert_eq!(back.time_ns, 77);
    assert!((back.accel[2] - 1.0).abs() < 1e-7);
    assert!((back.gyro[2] + 0.5).abs() < 1e-7);
    assert!(matches!(
        decoder.decode_points(&gram, &mut bytemuck::zeroed_box()),
        Err(PacketFault::WrongStream {
            stream: "point-cloud",
            ..
        })
    ));
}

/// Every bad datagram is refused with its kind, leaves the output untouched, and the
/// good datagrams around it still decode.
#[test]
fn each_kind_of_bad_datagram_is_counted_and_skipped() {
    let packet = scan_packet(96 * 4, 5000.0);
    let mut packetizer = Mid360Packetizer::new(DataType::CartesianHigh, TimestampType::Ptp);
    let grams = datagrams(&mut packetizer, &packet);
    let good = &grams[0];
    let mut cases: Vec<(&str, Vec<u8>)> = Vec::new();
    cases.push(("short", good[..20].to_vec()));
    let mut v = good.clone();
    v[0] = 5;
    cases.push(("wrong-version", v));
    cases.push(("length-mismatch", good[..good.len() - 14].to_vec()));
    let mut v = good.clone();
    v[10] = 9;
    cases.push(("unknown-data-type", v));
    let mut v = good.clone();
    v[5] = 95;
    cases.push(("point-count-mismatch", v));
    let mut v = good.clone();
    v[100] ^= 0x40;
    cases.push(("crc-mismatch", v));

    let mut decoder = Mid360Decoder::new(true, 0);
    let mut out: Box<LidarPacket> = bytemuck::zeroed_box();
    for (kind, bad) in &cases {
        let fault = decoder.decode_points(bad, &mut out).unwrap_err();
        assert_eq!(fault.kind_name(), *kind, "{fault}");
        assert_eq!(out.len, 0, "{kind}: the output was written");
    }
    for (kind, _) in &cases {
        let index = aeos_livox::faults::FAULT_KINDS
            .iter()
            .position(|k| k == kind)
            .unwrap();
        assert_eq!(decoder.counters().skipped[index], 1, "{kind}");
    }
    // The good ones still decode, in order, after all that.
    decoder.decode_points(&grams[0], &mut out).unwrap();
    assert_eq!(out.len, 96);
    // A duplicate goes back: skipped. A jump: the gap is counted, the datagram kept.
    let again = decoder.decode_points(&grams[0], &mut out).unwrap_err();
    assert!(matches!(
        again,
        PacketFault::CounterBackwards {
            previous: 0,
            got: 0
        }
    ));
    decoder.decode_points(&grams[3], &mut out).unwrap();
    assert_eq!(decoder.counters().lost_packets, 2);
    assert_eq!(decoder.counters().gaps, 1);
    assert_eq!(decoder.decoded(), [2, 0]);
    assert!(decoder.counters().summary().contains("lost=2"));
}

#[test]
fn a_counter_far_behind_is_a_restart_not_a_duplicate() {
    let packet = scan_packet(96, 5000.0);
    let mut packetizer = Mid360Packetizer::new(DataType::CartesianHigh, TimestampType::Ptp);
    let mut grams = Vec::new();
    for _ in 0..500 {
        grams.extend(datagrams(&mut packetizer, &packet));
    }
    let mut decoder = Mid360Decoder::new(true, 0);
    let mut out: Box<LidarPacket> = bytemuck::zeroed_box();
    decoder.decode_points(&grams[400], &mut out).unwrap();
    decoder.decode_points(&grams[0], &mut out).unwrap();
    assert_eq!(decoder.counters().counter_restarts, 1);
    assert_eq!(decoder.counters().skipped_total(), 0);
    let _ = Stream::Points;
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    /// Any bytes, and any good datagram with bytes changed: no panic, and either a fault
    /// or a packet whose length matches what the header said.
    #[test]
    fn arbitrary_datagrams_never_panic(
        bytes in proptest::collection::vec(any::<u8>(), 0..1500),
        flips in proptest::collection::vec((0usize..1380, any::<u8>()), 0..4),
    ) {
        let mut decoder = Mid360Decoder::new(false, 0);
        let mut out: Box<LidarPacket> = bytemuck::zeroed_box();
        let mut imu: RawImu = bytemuck::Zeroable::zeroed();
        let _ = decoder.decode_points(&bytes, &mut out);
        let _ = decoder.decode_imu(&bytes, &mut imu);
        let packet = scan_packet(96, 5000.0);
        let mut packetizer = Mid360Packetizer::new(DataType::CartesianHigh, TimestampType::Ptp);
        let mut gram = datagrams(&mut packetizer, &packet).remove(0);
        for (at, value) in flips {
            if at < gram.len() { gram[at] = value; }
        }
        if let Ok(decoded) = decoder.decode_points(&gram, &mut out) {
            prop_assert_eq!(decoded.points, out.len as usize);
            prop_assert!(out.len as usize <= aeos_types::PACKET_MAX_POINTS);
        }
    }
}

#[test]
fn datagrams_that_arrive_together_go_out_as_one_packet_with_the_same_points() {
    use aeos_livox::decoder::Append;
    let packet = scan_packet(2000, 5000.0);
    let mut packetizer = Mid360Packetizer::new(DataType::CartesianHigh, TimestampType::Ptp);
    let grams = datagrams(&mut packetizer, &packet);
    let mut decoder = Mid360Decoder::new(true, 0);
    let mut batch: Box<LidarPacket> = bytemuck::zeroed_box();
    for gram in &grams {
        assert!(matches!(
            decoder.append_points(gram, &mut batch),
            Ok(Append::Added(_))
        ));
    }
    assert_eq!(batch.len, 2000);
    assert_eq!(batch.time_ns, packet.time_ns);
    let mut alone = Mid360Decoder::new(true, 0);
    let one_by_one = decode_all(&mut alone, &grams);
    for ((t, p), q) in one_by_one.iter().zip(batch.points()) {
        assert_eq!(*t, batch.time_ns + u64::from(q.offset_ns));
        assert_eq!((p.x, p.y, p.z), (q.x, q.y, q.z));
    }
    // A full packet refuses the next datagram without consuming it.
    let mut more = datagrams(&mut packetizer, &packet);
    let Ok(Append::Full) = decoder.append_points(&more[0], &mut batch) else {
        panic!("a 2000-point packet took 96 more");
    };
    batch.len = 0;
    assert!(matches!(
        decoder.append_points(&more.remove(0), &mut batch),
        Ok(Append::Added(_))
    ));
    assert_eq!(decoder.counters().lost_packets, 0);
}
