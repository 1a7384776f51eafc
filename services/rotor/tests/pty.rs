//! The host link against the simulated MCU over a real pseudo-terminal pair, in real time:
//! the host opens the pty's slave by its path with the service's own `open_port`, the MCU
//! runs in a thread on the master. Bounds here are generous (real time on a loaded machine);
//! the tight ones are in the virtual-time unit tests.

#![cfg(unix)]

use std::f64::consts::TAU;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use aeos_rotor::driver::RotorDriver;
use aeos_rotor::link::{EncoderSample, Fault, Link, LinkConfig, LinkEvent};
use aeos_rotor::mcu_sim::{McuSim, McuSimConfig};
use aeos_rotor::serial::{open_port, Backoff, Port, PortSupervisor, SerialError};
use aeos_types::{monotonic_ns, MonotonicClock};
use serialport::{SerialPort, TTYPort};

const MS: u64 = 1_000_000;

/// The MCU end of one pty pair, running until stopped; gives the MCU back.
struct McuEnd {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<McuSim>,
}

impl McuEnd {
    /// A new pty pair; returns the slave's path for the host to open.
    fn start(mut mcu: McuSim) -> (McuEnd, String) {
        let (mut master, slave) = TTYPort::pair().expect("pty pair");
        let path = slave.name().expect("pty slave path");
        master.set_timeout(Duration::from_millis(1)).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            // Holding the pair's own slave keeps the pty alive until the host opens it.
            let _slave = slave;
            aeos_rotor::mcu_port::serve(&mut master, &mut mcu, &flag, |_| true);
            // Dropping the master and the slave removes the pty: the host's port is gone.
            mcu
        });
        (McuEnd { stop, thread }, path)
    }

    fn stop(self) -> McuSim {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().expect("the MCU thread must not panic")
    }
}

fn speed_from(samples: &[EncoderSample], from_ns: u64, to_ns: u64) -> f64 {
    let s: Vec<_> = samples
        .iter()
        .filter(|s| s.host_time_ns >= from_ns && s.host_time_ns <= to_ns)
        .collect();
    assert!(s.len() > 10, "{} samples in the window", s.len());
    let mut total = 0.0;
    for w in s.windows(2) {
        let mut d = w[1].angle() - w[0].angle();
        d -= TAU * (d / TAU).round();
        total += d;
    }
    let (a, b) = (s[0], s[s.len() - 1]);
    total / ((b.host_time_ns - a.host_time_ns) as f64 * 1e-9)
}

#[test]
fn host_link_against_the_simulated_mcu_over_a_pty() {
    let mcu_config = McuSimConfig::default();
    let clock = mcu_config.clock;
    let limits = mcu_config.motor;
    let (end, path) = McuEnd::start(McuSim::new(mcu_config, monotonic_ns()));
    let current_path = Arc::new(Mutex::new(path.clone()));
    let opener_path = current_path.clone();
    let opener = move || -> Result<Box<dyn Port>, SerialError> {
        let path = opener_path.lock().unwrap().clone();
        let port = open_port(&path, 921_600, Duration::from_millis(2))?;
        Ok(Box::new(port))
    };
    let supervisor = PortSupervisor::new(
        path,
        opener,
        Backoff::new(Duration::from_millis(20), Duration::from_millis(200)),
    );
    let config = LinkConfig {
        sync_period_ns: 100 * MS,
        ..LinkConfig::default()
    };
    let mut driver = RotorDriver::new(
        Link::new(config, monotonic_ns()),
        supervisor,
        MonotonicClock,
    );
    let mut events: Vec<(u64, LinkEvent)> = Vec::new();
    let mut clock_errors: Vec<i64> = Vec::new();

    // Phase 1: 4 rad/s at 10 Hz for 6 s.
    let t0 = monotonic_ns();
    let mut first_command = None;
    let mut next_command = t0;
    while monotonic_ns() < t0 + 6_000 * MS {
        let now = monotonic_ns();
        if now >= next_command {
            assert!(driver.set_motor_speed(4.0));
            first_command.get_or_insert(now);
            next_command = now + 100 * MS;
            // The clock error now: the host time the link gives the MCU's current time.
            if now > t0 + 4_000 * MS {
                let mapped = driver.link().clock().to_host_ns(clock.mcu_us(now)).unwrap();
                clock_errors.push(mapped as i64 - now as i64);
            }
        }
        driver.step(&mut |e| events.push((monotonic_ns(), e)));
    }
    let first_command = first_command.unwrap();
    let samples: Vec<EncoderSample> = events
        .iter()
        .filter_map(|(_, e)| match e {
            LinkEvent::Encoder(s) => Some(*s),
            _ => None,
        })
        .collect();
    let end1 = samples.last().unwrap().host_time_ns;
    let v = speed_from(&samples, end1 - 1_000 * MS, end1);
    assert!((v - 4.0).abs() < 0.02, "encoder speed {v} rad/s");
    // The ramp cannot beat the delay plus the acceleration limit (20 ms + 4/40 s), and
    // the MCU's reported speed reaches 4 rad/s well within the run.
    let reached = samples
        .iter()
        .find(|s| s.speed_rad_s >= 4.0 - 1e-3)
        .expect("the rotor reaches 4 rad/s");
    let ramp = reached.host_time_ns as i64 - first_command as i64;
    let min_ramp = (limits.command_delay_ns as f64 + 4.0 / limits.max_accel * 1e9) as i64;
    assert!(
        ramp >= min_ramp - 2 * MS as i64 && ramp < 1_000 * MS as i64,
        "4 rad/s after {} ms (physics allows {} ms at the earliest)",
        ramp / MS as i64,
        min_ramp / MS as i64
    );
    // Speed between samples never exceeds what the acceleration limit allows.
    let early = speed_from(&samples, first_command, first_command + 70 * MS);
    assert!(
        early <= limits.max_accel * 0.07 + 0.1,
        "early speed {early}"
    );
    let worst = clock_errors.iter().map(|e| e.abs()).max().unwrap();
    let mean = clock_errors.iter().sum::<i64>() / clock_errors.len() as i64;
    eprintln!(
        "pty: speed {v:.4} rad/s, ramp {} ms, clock error worst {} us mean {} us over {} checks, \
         filter bound {} us, skew {:.1} ppm (MCU runs +{} ppm)",
        ramp / MS as i64,
        worst / 1000,
        mean / 1000,
        clock_errors.len(),
        driver.link().clock().error_bound_ns().unwrap() / 1000,
        driver.link().clock().skew_ppm().unwrap(),
        clock.skew_ppm
    );
    assert!(clock_errors.len() >= 15);
    assert!(worst < 2 * MS as i64, "clock error {worst} ns");
    let c = driver.link().counters();
    assert_eq!(c.input_errors(), 0, "{c:?}");
    assert_eq!(c.sequence_gaps, 0, "{c:?}");

    // Phase 2: the MCU end disappears.
    let mcu = end.stop();
    assert!(!mcu.watchdog_tripped());
    let t1 = monotonic_ns();
    events.clear();
    while monotonic_ns() < t1 + 800 * MS {
        if monotonic_ns() >= next_command {
            driver.set_motor_speed(4.0);
            next_command = monotonic_ns() + 100 * MS;
        }
        driver.step(&mut |e| events.push((monotonic_ns(), e)));
    }
    assert!(
        events
            .iter()
            .any(|(_, e)| matches!(e, LinkEvent::Fault(Fault::Disconnected))),
        "{events:?}"
    );
    assert!(events
        .iter()
        .any(|(_, e)| matches!(e, LinkEvent::Fault(Fault::Stale { .. }))));
    assert!(driver.link().is_stale());
    assert!(!driver.port().is_open());
    assert!(
        driver.port().open_stats().0 >= 1,
        "the old path was retried"
    );

    // Phase 3: a new pty (the cable plugged back); the same MCU, which kept running, sees
    // nothing for the gap, so its watchdog trips, and the host's commands bring it back.
    let (end, path) = McuEnd::start(mcu);
    *current_path.lock().unwrap() = path;
    let t2 = monotonic_ns();
    events.clear();
    while monotonic_ns() < t2 + 2_000 * MS {
        if monotonic_ns() >= next_command {
            driver.set_motor_speed(4.0);
            next_command = monotonic_ns() + 100 * MS;
        }
        driver.step(&mut |e| events.push((monotonic_ns(), e)));
    }
    let mcu = end.stop();
    assert_eq!(driver.port().open_stats().1, 2, "reopened once");
    assert!(events
        .iter()
        .any(|(_, e)| matches!(e, LinkEvent::Recovered { .. })));
    assert!(!driver.link().is_stale() || !driver.port().is_open());
    let resumed: Vec<EncoderSample> = events
        .iter()
        .filter_map(|(_, e)| match e {
            LinkEvent::Encoder(s) => Some(*s),
            _ => None,
        })
        .collect();
    assert!(
        resumed.len() > 300,
        "{} samples after reconnecting",
        resumed.len()
    );
    let last = resumed.last().unwrap().host_time_ns;
    let v = speed_from(&resumed, last - 500 * MS, last);
    assert!((v - 4.0).abs() < 0.05, "speed after reconnecting {v}");
    assert_eq!(mcu.counters().watchdog_trips, 1, "{:?}", mcu.counters());
    eprintln!("pty reconnect: {:?}", driver.link().counters());
}
