//! Ingest benchmark: the LiDAR stream of the simulator's defaults (20 000 returns a 10 Hz
//! scan, one every 5 us, in packets of 2 000; about 3 % NaN, 2 % "no return" at the origin,
//! 1 % inside the blind zone and 1 % beyond the maximum range) with the rotor turning at
//! 8 rad/s and its encoder sampled at 400 Hz (4096 ticks a turn). Per scan, time the
//! `push_packet` of its packets (conversion, filtering and staging of every return) and
//! the `take_scan` that closes it (time order, rotor angle interpolated from the encoder
//! per point), and print p50/p99/max in ms. The encoder samples covering a scan are pushed
//! before it, outside the timing, as they arrive in flight.
//!
//! Run: `cargo bench -p aeos-ingest --bench ingest`

use std::time::Instant;

use aeos_ingest::{Ingest, IngestConfig};
use aeos_testkit::{Percentiles, TestRng};
use aeos_types::{Encoder, LidarPacket, LidarScan, RawEncoder, RawLidarPoint, Trace};
use bytemuck::Zeroable;

const SCANS: usize = 300;
const SCAN_PERIOD_NS: u64 = 100_000_000;
const POINTS_PER_SCAN: usize = 20_000;
const POINTS_PER_PACKET: usize = 2_000;
const POINT_SPACING_NS: u64 = SCAN_PERIOD_NS / POINTS_PER_SCAN as u64;
const ENCODER_PERIOD_NS: u64 = 2_500_000;
const TICKS_PER_REV: u32 = 4096;
const ROTOR_RATE_RAD_S: f64 = 8.0;

/// One return: mostly a wall 1 to 30 m away in a random direction, sometimes one that
/// ingest drops.
fn raw_return(rng: &mut TestRng, offset_ns: u32) -> RawLidarPoint {
    let kind = rng.uniform();
    let z = 2.0 * rng.uniform() - 1.0;
    let phi = std::f64::consts::TAU * rng.uniform();
    let s = (1.0 - z * z).sqrt();
    let range = if kind < 0.01 {
        0.05 // blind zone
    } else if kind < 0.02 {
        150.0 // beyond the maximum range
    } else {
        1.0 + 29.0 * rng.uniform()
    };
    let [x, y, z] = [s * phi.cos(), s * phi.sin(), z].map(|c| (c * range) as f32);
    let (x, y, z) = if kind > 0.97 {
        (f32::NAN, f32::NAN, f32::NAN) // no return, as NaN
    } else if kind > 0.95 {
        (0.0, 0.0, 0.0) // no return, at the origin
    } else {
        (x, y, z)
    };
    RawLidarPoint {
        x,
        y,
        z,
        intensity: (100.0 * rng.uniform()) as f32,
        offset_ns,
        tag: 0,
    }
}

/// The packets of scan `index`, in `packets`.
fn scan_packets(rng: &mut TestRng, index: usize, packets: &mut [Box<LidarPacket>]) {
    let scan_start_ns = index as u64 * SCAN_PERIOD_NS;
    for (p, packet) in packets.iter_mut().enumerate() {
        let first_point = p * POINTS_PER_PACKET;
        packet.time_ns = scan_start_ns + first_point as u64 * POINT_SPACING_NS;
        packet.trace = Trace::zeroed();
        packet.trace.origin_time_ns = packet.time_ns;
        packet.sensor_id = 0;
        packet.len = POINTS_PER_PACKET as u32;
        for (i, point) in packet.points[..POINTS_PER_PACKET].iter_mut().enumerate() {
            *point = raw_return(rng, (i as u64 * POINT_SPACING_NS) as u32);
        }
    }
}

fn encoder_at(time_ns: u64) -> RawEncoder {
    let angle = ROTOR_RATE_RAD_S * time_ns as f64 * 1e-9;
    let turns = angle / std::f64::consts::TAU;
    let ticks = ((turns - turns.floor()) * f64::from(TICKS_PER_REV)).round() as u32;
    RawEncoder {
        trace: Trace::zeroed(),
        time_ns,
        ticks: ticks % TICKS_PER_REV,
        ticks_per_rev: TICKS_PER_REV,
    }
}

fn percentiles(name: &str, samples: &[f64]) {
    let s = Percentiles::from_ms(samples.iter().copied()).ms();
    println!(
        "{name:<26} min {:.3} ms  p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms",
        s.min, s.p50, s.p99, s.max
    );
}

fn main() {
    let config = IngestConfig::default();
    let mut ingest = Ingest::new(config).expect("default config is valid");
    let mut rng = TestRng::new(0x1234_5678_9abc_def1);
    let mut packets: Vec<Box<LidarPacket>> = (0..POINTS_PER_SCAN / POINTS_PER_PACKET)
        .map(|_| bytemuck::zeroed_box::<LidarPacket>())
        .collect();
    let mut scan = bytemuck::zeroed_box::<LidarScan>();
    let mut spare = bytemuck::zeroed_box::<LidarScan>();
    let mut encoder_out = Encoder::zeroed();
    let mut next_encoder_ns = 0;

    let (mut push_ms, mut take_ms, mut scan_ms) = (Vec::new(), Vec::new(), Vec::new());
    let (mut kept, mut dropped, mut checksum) = (0u64, 0u64, 0.0f64);
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;

    for index in 0..SCANS {
        scan_packets(&mut rng, index, &mut packets);
        // The encoder past the scan's end, so that the scan is ready when it closes.
        let scan_end_ns = (index as u64 + 1) * SCAN_PERIOD_NS;
        while next_encoder_ns <= scan_end_ns + ENCODER_PERIOD_NS {
            ingest
                .push_encoder(&encoder_at(next_encoder_ns), &mut encoder_out)
                .expect("valid encoder sample");
            next_encoder_ns += ENCODER_PERIOD_NS;
        }

        let start = Instant::now();
        for packet in &packets {
            ingest.push_packet(packet).expect("valid packet");
        }
        let pushed = Instant::now();
        let taken = ingest.take_scan(&mut scan);
        let take_time = ms(pushed);
        let scan_time = ms(start);
        assert!(
            taken,
            "scan {index} should be complete after its last packet"
        );
        assert!(!ingest.take_scan(&mut spare), "one scan per period");

        push_ms.push((pushed - start).as_secs_f64() * 1e3);
        take_ms.push(take_time);
        scan_ms.push(scan_time);
        kept += u64::from(scan.len);
        dropped += u64::from(scan.dropped_nonfinite + scan.dropped_blind + scan.dropped_far);
        checksum += scan.points().iter().map(|p| f64::from(p.x)).sum::<f64>();
    }

    println!(
        "ingest: {SCANS} scans x {POINTS_PER_SCAN} returns in packets of {POINTS_PER_PACKET} \
         (mean {:.0} points kept and {:.0} dropped a scan, checksum {checksum:.1})",
        kept as f64 / SCANS as f64,
        dropped as f64 / SCANS as f64
    );
    percentiles("push_packet (per scan)", &push_ms);
    percentiles("take_scan", &take_ms);
    percentiles("whole scan", &scan_ms);
}
