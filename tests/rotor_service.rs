//! `aeos service rotor` as a process against the simulated MCU on a pseudo-terminal: the
//! commanded speed comes back in the encoder samples, corrupted bytes are counted, the port
//! unplugged and plugged in again (a new terminal behind the same link) is reported and
//! resumed, the MCU's watchdog takes over when the commands stop, and the service survives
//! all of it and stops cleanly.

mod common;

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use aeos_bus::{monotonic_ns, Delivery};
use aeos_rotor::mcu_sim::{McuSim, McuSimConfig};
use aeos_types::{MotorCommand, RawEncoder};
use common::*;
use serialport::{SerialPort, TTYPort};

/// The MCU on a new terminal linked at `link`; corrupts bytes to the host while
/// `corrupt` is set.
struct Mcu {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<McuSim>,
}

impl Mcu {
    fn start(link: &Path, corrupt: Arc<AtomicBool>) -> Mcu {
        let (mut mcu_end, host_end) = TTYPort::pair().expect("pty pair");
        let device = host_end.name().expect("device name");
        let _ = std::fs::remove_file(link);
        std::os::unix::fs::symlink(&device, link).expect("link the terminal");
        mcu_end
            .set_timeout(Duration::from_millis(1))
            .expect("timeout");
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let _host_end = host_end;
            let mut mcu = McuSim::new(McuSimConfig::default(), monotonic_ns());
            aeos_rotor::mcu_port::serve(&mut mcu_end, &mut mcu, &flag, |mcu| {
                mcu.faults_mut().tx_corrupt_probability = if corrupt.load(Ordering::Relaxed) {
                    0.002
                } else {
                    0.0
                };
                true
            });
            mcu
        });
        Mcu { stop, thread }
    }

    fn unplug(self) -> McuSim {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().expect("the MCU thread")
    }
}

/// The mean speed of the encoder samples received in the last `window`.
fn speed_over(samples: &[RawEncoder], window_ns: u64) -> f64 {
    let last = samples.last().expect("samples").time_ns;
    let recent: Vec<&RawEncoder> = samples
        .iter()
        .filter(|s| s.time_ns + window_ns >= last)
        .collect();
    assert!(recent.len() > 20, "{} samples", recent.len());
    let angle = |s: &RawEncoder| s.ticks as f64 / s.ticks_per_rev as f64 * std::f64::consts::TAU;
    let mut total = 0.0;
    for w in recent.windows(2) {
        let mut d = angle(w[1]) - angle(w[0]);
        d -= std::f64::consts::TAU * (d / std::f64::consts::TAU).round();
        total += d;
    }
    total / ((recent[recent.len() - 1].time_ns - recent[0].time_ns) as f64 * 1e-9)
}

#[test]
fn the_rotor_service_survives_a_bad_line_an_unplugged_port_and_a_silent_controller() {
    let domain = Domain::new("rotor_service", Delivery::Realtime);
    let dir = temp_dir();
    let link = dir.path().join("rotor-tty");
    let config = file_in(&dir, "rotor.toml");
    std::fs::write(
        &config,
        format!(
            "[rotor]\nport = \"{}\"\nreconnect_max_ms = 500\n",
            link.display()
        ),
    )
    .expect("config");
    // The service first: a child started later would inherit the terminal's descriptors and
    // keep it alive after the MCU unplugs it. It waits for the port to appear.
    let mut service = domain.spawn(&["service", "rotor", "--config", path_str(&config)]);
    let corrupt = Arc::new(AtomicBool::new(false));
    let mcu = Mcu::start(&link, Arc::clone(&corrupt));

    let bus = domain.bus("test_rotor");
    let mut commands = bus.publisher::<MotorCommand>().expect("publisher");
    let encoder = bus.subscriber::<RawEncoder>().expect("subscriber");
    let mut samples: Vec<RawEncoder> = Vec::new();
    let mut seq = 0u64;
    let mut fly = |seconds: f64, speed: Option<f64>, samples: &mut Vec<RawEncoder>| {
        let end = monotonic_ns() + (seconds * 1e9) as u64;
        while monotonic_ns() < end {
            if let Some(v) = speed {
                let mut c: MotorCommand = bytemuck::Zeroable::zeroed();
                c.time_ns = monotonic_ns();
                c.angular_velocity = v;
                c.trace.seq = seq;
                seq += 1;
                commands.publish_copy(&c).expect("command");
            }
            encoder.drain(|s| samples.push(*s)).expect("encoder");
            std::thread::sleep(Duration::from_millis(100));
        }
    };

    // Commanded 4 rad/s, the encoder says 4 rad/s.
    fly(3.0, Some(4.0), &mut samples);
    let speed = speed_over(&samples, 1_000_000_000);
    assert!(
        (speed - 4.0).abs() < 0.05,
        "encoder speed {speed} rad/s for 4 commanded"
    );

    // A noisy line for a second: counted, and the samples keep coming.
    corrupt.store(true, Ordering::Relaxed);
    let before = samples.len();
    fly(1.0, Some(4.0), &mut samples);
    corrupt.store(false, Ordering::Relaxed);
    assert!(
        samples.len() > before + 200,
        "{} samples on a noisy line",
        samples.len() - before
    );

    // Unplugged: nothing arrives, the service keeps running.
    let unplugged = mcu.unplug();
    fly(1.5, Some(4.0), &mut samples);
    assert!(
        service.is_running(),
        "the service died with the port\n{}",
        service.stderr_text()
    );
    samples.clear();

    // Plugged in again (a rebooted MCU behind the same path): samples resume at 4 rad/s.
    let mcu = Mcu::start(&link, Arc::clone(&corrupt));
    fly(4.0, Some(4.0), &mut samples);
    assert!(
        !samples.is_empty(),
        "no samples after the reconnect\n{}",
        service.stderr_text()
    );
    let speed = speed_over(&samples, 1_000_000_000);
    assert!(
        (speed - 4.0).abs() < 0.05,
        "after the reconnect: {speed} rad/s"
    );

    // The controller falls silent: the MCU's watchdog takes the rotor to its safe speed.
    fly(1.5, None, &mut samples);
    let rebooted = mcu.unplug();
    assert!(
        rebooted.watchdog_tripped(),
        "the MCU's watchdog did not fire"
    );
    assert!(
        rebooted.motor().target().abs() < 1e-9,
        "safe speed is 0, target {}",
        rebooted.motor().target()
    );
    assert!(unplugged.counters().commands > 20);

    service.signal(libc::SIGINT);
    let status = service.wait(Duration::from_secs(10));
    let log = service.stderr_text();
    assert!(status.success(), "exit {status:?}\n{log}");
    let counter = |name: &str| -> u64 {
        let at = log
            .find(&format!("{name}: "))
            .unwrap_or_else(|| panic!("no {name} in\n{log}"));
        log[at + name.len() + 2..]
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .and_then(|n| n.parse().ok())
            .unwrap_or(0)
    };
    assert!(counter("crc_errors") > 0, "no CRC error counted\n{log}");
    assert!(
        counter("disconnects") >= 1,
        "the unplugging was not reported\n{log}"
    );
    assert!(log.contains("Disconnected"), "{log}");
}
