//! The Mid-360 route end to end: `aeos fly` with `[sim] output = "livox-udp"` sends the
//! simulated scans and IMU as Mid-360 datagrams on loopback, `aeos service livox`
//! configures the emulated sensor over the control protocol and publishes what it
//! receives. The odometry equals the direct route's to the quantisation of the points
//! (32-bit millimetres; 16-bit centimetres cost more and are reported, not bounded tight),
//! also while another sender fires every kind of bad datagram at the driver.

mod common;

use std::path::Path;
use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

fn poses(path: &Path) -> Vec<[f64; 8]> {
    let text = std::fs::read_to_string(path).expect("estimate.tum");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|x| x.parse().expect("number"))
                .collect();
            v.try_into().expect("8 columns")
        })
        .collect()
}

/// A configuration whose six ports are this test run's own.
fn livox_config(dir: &tempfile::TempDir, data_type: &str, base_port: u16) -> std::path::PathBuf {
    let text = format!(
        "[sim]\noutput = \"livox-udp\"\n\n[livox]\nlidar_ip = \"127.0.0.1\"\nhost_ip = \"127.0.0.1\"\n\
         bind_ip = \"127.0.0.1\"\ndata_type = \"{data_type}\"\npoint_data_port = {}\nimu_data_port = {}\n\
         command_port = {}\nlidar_command_port = {}\nlidar_point_data_port = {}\nlidar_imu_data_port = {}\n",
        base_port,
        base_port + 1,
        base_port + 2,
        base_port + 3,
        base_port + 4,
        base_port + 5
    );
    let path = file_in(dir, &format!("livox-{data_type}.toml"));
    std::fs::write(&path, text).expect("write the configuration");
    path
}

/// A good point-cloud datagram made bad in each way the driver checks before the counter.
fn bad_datagrams() -> Vec<(&'static str, Vec<u8>)> {
    use aeos_livox::header::{DataType, TimestampType};
    let mut packet: Box<aeos_types::LidarPacket> = bytemuck::zeroed_box();
    packet.len = 96;
    for (i, p) in packet.points[..96].iter_mut().enumerate() {
        p.x = 5.0;
        p.offset_ns = i as u32 * 5000;
    }
    let mut packetizer =
        aeos_livox::Mid360Packetizer::new(DataType::CartesianHigh, TimestampType::Ptp);
    let mut good = Vec::new();
    packetizer
        .points(&packet, |d| {
            good = d.to_vec();
            Ok::<_, ()>(())
        })
        .expect("packetize");
    let changed = |at: usize, value: u8| {
        let mut v = good.clone();
        v[at] = value;
        v
    };
    vec![
        ("short", good[..20].to_vec()),
        ("wrong-version", changed(0, 7)),
        ("length-mismatch", good[..good.len() - 3].to_vec()),
        ("unknown-data-type", changed(10, 9)),
        ("point-count-mismatch", changed(5, 50)),
        ("crc-mismatch", changed(200, good[200] ^ 0x10)),
    ]
}

fn fly(domain: &Domain, out: &Path, config: Option<&Path>) -> String {
    let mut args = vec![
        "fly",
        "--policy",
        "fixed-fast",
        "--duration",
        "8",
        "--out",
        path_str(out),
    ];
    if let Some(config) = config {
        args.extend(["--config", path_str(config)]);
    }
    let mut command = domain.aeos(&args);
    command.env("RUST_LOG", "warn,aeos::services::livox=info");
    let mut proc = Proc::spawn(command, &args);
    let status = proc.wait(Duration::from_secs(120));
    let log = format!("{}\n{}", proc.stdout_text(), proc.stderr_text());
    assert!(status.success(), "aeos fly failed\n{log}");
    log
}

#[test]
fn the_livox_route_flies_like_the_direct_one() {
    let domain = Domain::new("livox_route", Delivery::Realtime);
    let dir = temp_dir();
    let base_port = 20_000 + (std::process::id() % 4000) as u16 * 6;
    let direct = dir.path().join("direct");
    fly(&domain, &direct, None);
    let reference = poses(&direct.join("estimate.tum"));
    assert!(reference.len() >= 75, "{} poses", reference.len());

    for (data_type, tolerance_m) in [("cartesian-high", 0.01), ("cartesian-low", 0.10)] {
        let out = dir.path().join(data_type);
        let config = livox_config(&dir, data_type, base_port);
        // Into the first flight, bad datagrams from another sender, all through it.
        let injector = (data_type == "cartesian-high").then(|| {
            std::thread::spawn(move || {
                let socket = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
                let bad = bad_datagrams();
                for round in 0..40 {
                    std::thread::sleep(Duration::from_millis(250));
                    for (_, datagram) in &bad {
                        let _ = socket.send_to(datagram, ("127.0.0.1", base_port));
                    }
                    let _ = round;
                }
                bad.into_iter().map(|(kind, _)| kind).collect::<Vec<_>>()
            })
        });
        let log = fly(&domain, &out, Some(&config));
        assert!(
            log.contains("configured"),
            "{data_type}: the sensor was not configured\n{log}"
        );
        let stopped = log
            .lines()
            .find(|l| l.contains("livox: stopped"))
            .unwrap_or_else(|| panic!("{data_type}: no livox summary\n{log}"));
        match injector {
            None => assert!(stopped.contains("skipped: none"), "{data_type}: {stopped}"),
            Some(injector) => {
                for kind in injector.join().expect("injector") {
                    assert!(
                        stopped.contains(&format!("{kind}=")),
                        "{kind} not counted: {stopped}"
                    );
                }
                assert!(
                    !stopped.contains("lost="),
                    "bad datagrams moved the counter: {stopped}"
                );
            }
        }
        assert!(stopped.contains("timestamps PTP"), "{data_type}: {stopped}");

        let estimate = poses(&out.join("estimate.tum"));
        assert_eq!(
            estimate.len(),
            reference.len(),
            "{data_type}: pose count\n{log}"
        );
        let mut worst = 0.0f64;
        for (a, b) in estimate.iter().zip(&reference) {
            assert_eq!(a[0], b[0], "{data_type}: stamps differ");
            let d = ((a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2) + (a[3] - b[3]).powi(2)).sqrt();
            worst = worst.max(d);
        }
        eprintln!("{data_type}: largest position difference to the direct route {worst:.4} m");
        assert!(
            worst < tolerance_m,
            "{data_type}: {worst} m from the direct route"
        );
    }
}
