//! Ingest benchmark: the LiDAR stream of the simulator's defaults (20 000 returns a 10 Hz
//! scan, one every 5 us, in packets of 2 000; about 3 % NaN, 2 % "no return" at the origin,
//! 1 % inside the blind zone and 1 % beyond the maximum range) with the rotor turning at
//! 8 rad/s and its encoder sampled at 400 Hz (4096 ticks a turn). Per scan, time the
//! `push_packet` of its packets (conversion, filtering and staging of every return) and
//! the `take_scan` that closes it (time order, rotor angle interpolated from the encoder
//! per point), and print p50/p99/max in ms. The encoder samples covering a scan are pushed
//! before it, outside the timing, as they arrive in flight. Two ingests run scan by scan
//! in turn, one writing scans with the baseline instruction set and one with this CPU's
//! best, and their scans are checked byte for byte.
//!
//! Run: `cargo bench -p aeos-ingest --bench ingest`

use std::time::Instant;

use aeos_ingest::{Ingest, IngestConfig};
use aeos_isa::Isa;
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
        "{name:<30} min {:.3} ms  p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms",
        s.min, s.p50, s.p99, s.max
    );
}

/// One ingest and its timings.
struct Run {
    name: String,
    ingest: Ingest,
    scan: Box<LidarScan>,
    push_ms: Vec<f64>,
    take_ms: Vec<f64>,
    scan_ms: Vec<f64>,
}

fn main() {
    let config = IngestConfig::default();
    // The baseline and this CPU's best instruction set, scan by scan in turn, so that the
    // machine's drift falls on both.
    let mut isas = vec![Isa::baseline()];
    if Isa::detect() != Isa::baseline() {
        isas.push(Isa::detect());
    }
    let mut runs: Vec<Run> = isas
        .iter()
        .map(|&isa| Run {
            name: format!("{:?}", isa.level()),
            ingest: Ingest::with_isa(config.clone(), isa).expect("default config is valid"),
            scan: bytemuck::zeroed_box::<LidarScan>(),
            push_ms: Vec::new(),
            take_ms: Vec::new(),
            scan_ms: Vec::new(),
        })
        .collect();
    let mut rng = TestRng::new(0x1234_5678_9abc_def1);
    let mut packets: Vec<Box<LidarPacket>> = (0..POINTS_PER_SCAN / POINTS_PER_PACKET)
        .map(|_| bytemuck::zeroed_box::<LidarPacket>())
        .collect();
    let mut spare = bytemuck::zeroed_box::<LidarScan>();
    let mut encoder_out = Encoder::zeroed();
    let mut next_encoder_ns = 0;

    let (mut kept, mut dropped, mut checksum) = (0u64, 0u64, 0.0f64);
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;

    for index in 0..SCANS {
        scan_packets(&mut rng, index, &mut packets);
        // The encoder past the scan's end, so that the scan is ready when it closes.
        let scan_end_ns = (index as u64 + 1) * SCAN_PERIOD_NS;
        while next_encoder_ns <= scan_end_ns + ENCODER_PERIOD_NS {
            for run in &mut runs {
                run.ingest
                    .push_encoder(&encoder_at(next_encoder_ns), &mut encoder_out)
                    .expect("valid encoder sample");
            }
            next_encoder_ns += ENCODER_PERIOD_NS;
        }

        for run in &mut runs {
            let start = Instant::now();
            for packet in &packets {
                run.ingest.push_packet(packet).expect("valid packet");
            }
            let pushed = Instant::now();
            let taken = run.ingest.take_scan(&mut run.scan);
            let take_time = ms(pushed);
            let scan_time = ms(start);
            assert!(
                taken,
                "scan {index} should be complete after its last packet"
            );
            assert!(!run.ingest.take_scan(&mut spare), "one scan per period");
            run.push_ms.push((pushed - start).as_secs_f64() * 1e3);
            run.take_ms.push(take_time);
            run.scan_ms.push(scan_time);
        }
        let first = bytemuck::bytes_of(&*runs[0].scan);
        for run in &runs[1..] {
            assert!(
                bytemuck::bytes_of(&*run.scan) == first,
                "scan {index}: {} differs from {}",
                run.name,
                runs[0].name
            );
        }
        let scan = &runs[0].scan;
        kept += u64::from(scan.len);
        dropped += u64::from(scan.dropped_nonfinite + scan.dropped_blind + scan.dropped_far);
        checksum += scan.points().iter().map(|p| f64::from(p.x)).sum::<f64>();
    }

    println!(
        "ingest: {SCANS} scans x {POINTS_PER_SCAN} returns in packets of {POINTS_PER_PACKET} \
         (mean {:.0} points kept and {:.0} dropped a scan, checksum {checksum:.1}); every \
         scan byte-identical on {}",
        kept as f64 / SCANS as f64,
        dropped as f64 / SCANS as f64,
        runs.iter()
            .map(|r| r.name.as_str())
            .collect::<Vec<_>>()
            .join(" and ")
    );
    for run in &runs {
        percentiles(&format!("push_packet, {}", run.name), &run.push_ms);
        percentiles(&format!("take_scan, {}", run.name), &run.take_ms);
        percentiles(&format!("whole scan, {}", run.name), &run.scan_ms);
    }
    if let [baseline, best] = &runs[..] {
        let p50 = |v: &[f64]| Percentiles::from_ms(v.iter().copied()).ms().p50;
        println!(
            "take_scan p50 {} / {}: {:.2}",
            best.name,
            baseline.name,
            p50(&best.take_ms) / p50(&baseline.take_ms)
        );
    }
}
