//! The Mid-360 driver's cost: 200,000 points/s in 96-point datagrams (2,083 a second) plus
//! the 200 Hz IMU, as the sensor sends them.
//!
//! 1. Decoding alone, over 10 s of data: CPU per second of data, per datagram p50/p99,
//!    and the same with a 2,048-point packet zeroed per datagram (the service loans a
//!    zeroed packet per wake-up; on a real sensor a wake-up is one datagram).
//! 2. On loopback at the sensor's rate for 10 s: a sender thread sends each datagram at its
//!    time, the receiver polls, receives and decodes as `aeos service livox` does. The
//!    latency is from `send_to` returning to the datagram decoded; the receiver's CPU time
//!    (getrusage of its thread) per second of data.
//!
//! Run: `cargo bench -p aeos-livox --bench driver`

use std::net::{SocketAddrV4, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use aeos_livox::decoder::Append;
use aeos_livox::header::{DataType, TimestampType};
use aeos_livox::{Mid360Decoder, Mid360Packetizer};
use aeos_testkit::Percentiles;
use aeos_types::{LidarPacket, RawImu, RawLidarPoint};

const SECONDS: u64 = 10;
const POINT_PERIOD_NS: u64 = 5_000;
const IMU_PERIOD_NS: u64 = 5_000_000;

/// Every datagram of `SECONDS` of data, in time order, with its time and stream.
fn datagrams(data_type: DataType) -> Vec<(u64, bool, Vec<u8>)> {
    let mut packetizer = Mid360Packetizer::new(data_type, TimestampType::Ptp);
    let mut out = Vec::new();
    let mut packet: Box<LidarPacket> = bytemuck::zeroed_box();
    // Ten datagrams' worth at a time: 960 points, 4.8 ms.
    let points_per_packet = 960usize;
    let packet_ns = points_per_packet as u64 * POINT_PERIOD_NS;
    let mut next_imu_ns = 0;
    for n in 0..SECONDS * 1_000_000_000 / packet_ns {
        packet.time_ns = n * packet_ns;
        packet.len = points_per_packet as u32;
        for (k, p) in packet.points[..points_per_packet].iter_mut().enumerate() {
            let a = (n * points_per_packet as u64 + k as u64) as f32 * 1e-3;
            *p = RawLidarPoint {
                x: 12.0 * a.cos(),
                y: 12.0 * a.sin(),
                z: 0.5 * (3.0 * a).sin(),
                intensity: 100.0,
                offset_ns: (k as u64 * POINT_PERIOD_NS) as u32,
                tag: 0,
            };
        }
        let grams_before = out.len();
        packetizer
            .points(&packet, |d| {
                out.push((0, false, d.to_vec()));
                Ok::<_, ()>(())
            })
            .ok();
        // Each datagram leaves when its last point is taken.
        for (j, gram) in out[grams_before..].iter_mut().enumerate() {
            gram.0 = packet.time_ns + (j as u64 + 1) * 96 * POINT_PERIOD_NS;
        }
        while next_imu_ns < packet.time_ns + packet_ns {
            let mut sample: RawImu = bytemuck::Zeroable::zeroed();
            sample.time_ns = next_imu_ns;
            sample.accel = [0.0, 0.0, 9.80665];
            packetizer
                .imu(&sample, |d| {
                    out.push((sample.time_ns, true, d.to_vec()));
                    Ok::<_, ()>(())
                })
                .ok();
            next_imu_ns += IMU_PERIOD_NS;
        }
    }
    out.sort_by_key(|g| g.0);
    out
}

fn decode_alone(grams: &[(u64, bool, Vec<u8>)], zero_per_datagram: bool) {
    let mut decoder = Mid360Decoder::new(true, 0);
    let mut packet: Box<LidarPacket> = bytemuck::zeroed_box();
    let mut imu: RawImu = bytemuck::Zeroable::zeroed();
    let mut per_datagram = Percentiles::new();
    let start = Instant::now();
    for (_, is_imu, gram) in grams {
        let t = Instant::now();
        if *is_imu {
            decoder.decode_imu(gram, &mut imu).ok();
        } else {
            if zero_per_datagram {
                *packet = bytemuck::Zeroable::zeroed();
            }
            decoder.decode_points(gram, &mut packet).ok();
        }
        per_datagram.record_duration(t.elapsed());
    }
    let total = start.elapsed();
    std::hint::black_box(&packet);
    assert_eq!(decoder.counters().skipped_total(), 0);
    let per_second_ms = total.as_secs_f64() * 1e3 / SECONDS as f64;
    let us = per_datagram.summary(1e3);
    println!(
        "  decode{}: {per_second_ms:.2} ms CPU per second of data ({:.2} % of a core); per datagram p50 {:.2} us, p99 {:.2} us",
        if zero_per_datagram { " + zeroed packet" } else { "" },
        per_second_ms / 10.0,
        us.p50,
        us.p99
    );
}

fn thread_cpu_ns() -> u64 {
    // SAFETY: rusage is plain integers, for which all zeros is a valid value.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `usage` is a valid rusage to write into.
    unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut usage) };
    let tv = |t: libc::timeval| t.tv_sec as u64 * 1_000_000_000 + t.tv_usec as u64 * 1000;
    tv(usage.ru_utime) + tv(usage.ru_stime)
}

fn loopback(grams: Vec<(u64, bool, Vec<u8>)>) {
    let receiver = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let to: SocketAddrV4 = match receiver.local_addr().expect("address") {
        std::net::SocketAddr::V4(a) => a,
        _ => unreachable!(),
    };
    receiver.set_nonblocking(true).expect("nonblocking");
    let count = grams.iter().filter(|g| !g.1).count();
    let sent_at: Arc<Vec<AtomicU64>> = Arc::new((0..count).map(|_| AtomicU64::new(0)).collect());
    let epoch = Instant::now();
    let sender = {
        let sent_at = Arc::clone(&sent_at);
        std::thread::spawn(move || {
            let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
            let start = Instant::now() + Duration::from_millis(50);
            let mut k = 0;
            for (time_ns, is_imu, gram) in &grams {
                let due = start + Duration::from_nanos(*time_ns);
                while let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
                socket.send_to(gram, to).expect("send");
                if !is_imu {
                    sent_at[k].store(epoch.elapsed().as_nanos() as u64, Ordering::Relaxed);
                    k += 1;
                }
            }
        })
    };
    let mut decoder = Mid360Decoder::new(true, 0);
    let mut packet: Box<LidarPacket> = bytemuck::zeroed_box();
    let mut imu: RawImu = bytemuck::Zeroable::zeroed();
    let mut buffer = [0u8; 2048];
    let mut latency = Percentiles::new();
    let cpu0 = thread_cpu_ns();
    let mut received = 0usize;
    let deadline = Instant::now() + Duration::from_secs(SECONDS + 5);
    while received < count && Instant::now() < deadline {
        let mut fd = libc::pollfd {
            fd: receiver.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        unsafe { libc::poll(&mut fd, 1, 100) };
        *packet = bytemuck::Zeroable::zeroed();
        while let Ok(len) = receiver.recv(&mut buffer) {
            let gram = &buffer[..len];
            if gram[10] == 0 {
                decoder.decode_imu(gram, &mut imu).ok();
                continue;
            }
            if let Ok(Append::Full) = decoder.append_points(gram, &mut packet) {
                *packet = bytemuck::Zeroable::zeroed();
                decoder.append_points(gram, &mut packet).ok();
            }
            let now = epoch.elapsed().as_nanos() as u64;
            let udp_cnt = u16::from_le_bytes([gram[7], gram[8]]) as usize;
            let sent = sent_at[udp_cnt].load(Ordering::Relaxed);
            if sent > 0 && now >= sent {
                latency.record(now - sent);
            }
            received += 1;
        }
    }
    let cpu = thread_cpu_ns() - cpu0;
    sender.join().expect("sender");
    let us = latency.summary(1e3);
    let per_second_ms = cpu as f64 / 1e6 / SECONDS as f64;
    println!(
        "  loopback at 200,000 points/s: {received} of {count} datagrams, {} lost by counter; receiver {per_second_ms:.1} ms CPU per second of data ({:.1} % of a core); send-to-decoded p50 {:.1} us, p90 {:.1} us, p99 {:.1} us, max {:.1} us",
        decoder.counters().lost_packets,
        per_second_ms / 10.0,
        us.p50,
        us.p90,
        us.p99,
        us.max
    );
}

fn main() {
    for data_type in [DataType::CartesianHigh, DataType::CartesianLow] {
        let grams = datagrams(data_type);
        println!("{data_type:?}: {} datagrams for {SECONDS} s", grams.len());
        decode_alone(&grams, false);
        decode_alone(&grams, true);
        if data_type == DataType::CartesianHigh {
            loopback(grams);
        }
    }
}
