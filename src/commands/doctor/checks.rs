//! The checks of `aeos doctor`, one function each.

use std::path::Path;

use super::{network, Finding};
use crate::onboard_config::OnboardConfig;

/// What the whole pipeline and its recorder map in `/dev/shm`: 108 MiB apparent size,
/// measured at the peak of `aeos fly` (`du -sk --apparent-size /dev/shm`, sampled every
/// 0.25 s). Twice that leaves room for a restarted process's segments beside the old ones.
const SHM_MEASURED_BYTES: u64 = 108 << 20;

pub fn all(config: &OnboardConfig) -> Vec<Finding> {
    let mut findings = vec![
        shared_memory(Path::new("/dev/shm")),
        realtime_scheduling(),
        realtime_runtime(),
        cpu_idle(
            config.supervisor.max_cpu_wake_latency_us,
            config.supervisor.realtime_priority,
        ),
        udp_receive_buffer(config.livox.receive_buffer_bytes),
        iceoryx2_config(),
        serial_port(
            Path::new(&config.rotor.port),
            config.services.iter().any(|s| s.name == "rotor"),
        ),
    ];
    findings.extend(network::livox_subnet(&config.livox));
    findings
}

fn shared_memory(path: &Path) -> Finding {
    const WHAT: &str = "/dev/shm size";
    let Ok(c_path) = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()) else {
        return Finding::fail(WHAT, "path is not valid", "mount a tmpfs on /dev/shm");
    };
    // SAFETY: statvfs is plain integers, for which all zeros is a valid value.
    let mut stat: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: a valid NUL-terminated path and a statvfs to write into.
    if unsafe { libc::statvfs(c_path.as_ptr(), &mut stat) } != 0 {
        return Finding::fail(
            WHAT,
            format!("{}: {}", path.display(), std::io::Error::last_os_error()),
            "mount a tmpfs on /dev/shm (iceoryx2 keeps every topic there)",
        );
    }
    let size = stat.f_blocks as u64 * stat.f_frsize as u64;
    let free = stat.f_bavail as u64 * stat.f_frsize as u64;
    let found = format!(
        "{} MiB, {} MiB free (the pipeline maps about {} MiB)",
        size >> 20,
        free >> 20,
        SHM_MEASURED_BYTES >> 20
    );
    let fix = format!(
        "`mount -o remount,size=512M /dev/shm` (in Docker: `--shm-size=512m`); at least {} MiB",
        (2 * SHM_MEASURED_BYTES) >> 20
    );
    if free < SHM_MEASURED_BYTES {
        Finding::fail(WHAT, found, fix)
    } else if free < 2 * SHM_MEASURED_BYTES {
        Finding::warn(WHAT, found, fix)
    } else {
        Finding::ok(WHAT, found)
    }
}

/// Tries SCHED_FIFO on this thread and goes back to where it was.
fn realtime_scheduling() -> Finding {
    const WHAT: &str = "SCHED_FIFO";
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: a valid rlimit to write into.
    unsafe { libc::getrlimit(libc::RLIMIT_RTPRIO, &mut limit) };
    let refused = match crate::supervisor::realtime::fifo_permitted(1) {
        Ok(()) => {
            return Finding::ok(
                WHAT,
                format!("permitted (RLIMIT_RTPRIO {})", rlimit_text(limit.rlim_cur)),
            )
        }
        Err(e) => e,
    };
    Finding::warn(
        WHAT,
        format!(
            "not permitted: {refused} (RLIMIT_RTPRIO {})",
            rlimit_text(limit.rlim_cur)
        ),
        "run `aeos up` from the systemd unit in config/systemd/ (CPUSchedulingPolicy=fifo), \
         or allow it: `rtprio 60` for the user in /etc/security/limits.conf, or \
         `setcap cap_sys_nice+ep $(which aeos)`",
    )
}

fn rlimit_text(value: libc::rlim_t) -> String {
    if value == libc::RLIM_INFINITY {
        "unlimited".to_string()
    } else {
        value.to_string()
    }
}

/// What holds idle CPUs awake while the pipeline runs: the PM QoS request, or, where the
/// kernel has no cpuidle driver to honour it, the supervisor's pollers.
fn cpu_idle(max_cpu_wake_latency_us: i64, realtime_priority: u8) -> Finding {
    use crate::supervisor::wake_latency::WakeLatencyState;
    const WHAT: &str = "CPU idle";
    let driver = std::fs::read_to_string("/sys/devices/system/cpu/cpuidle/current_driver")
        .map_or_else(|_| "no cpuidle".to_owned(), |d| d.trim().to_owned());
    let realtime = crate::supervisor::realtime::stages_would_run_realtime(realtime_priority);
    match crate::supervisor::CpuWakeLatency::probe(max_cpu_wake_latency_us, realtime) {
        WakeLatencyState::Held(us) => Finding::ok(
            WHAT,
            format!("cpuidle driver {driver}: idle cores held to {us} us of wake-up latency"),
        ),
        WakeLatencyState::Polled(cores) => Finding::ok(
            WHAT,
            format!(
                "cpuidle driver {driver}, so idle cores halt whatever PM QoS asks: the \
                 supervisor polls {cores} core(s) on SCHED_IDLE while the pipeline runs \
                 (costs power; max_cpu_wake_latency_us = -1 turns it off)"
            ),
        ),
        WakeLatencyState::Halting => Finding::warn(
            WHAT,
            format!(
                "cpuidle driver {driver}, so idle cores halt whatever PM QoS asks, and the \
                 stages are not on SCHED_FIFO, which polling them needs"
            ),
            "allow SCHED_FIFO (see the SCHED_FIFO check) with realtime_priority > 0",
        ),
        WakeLatencyState::Off => Finding::ok(
            WHAT,
            format!(
                "cpuidle driver {driver}: idle states left alone (max_cpu_wake_latency_us < 0)"
            ),
        ),
        WakeLatencyState::Refused => Finding::warn(
            WHAT,
            "/dev/cpu_dma_latency cannot be held: idle cores may wake slowly",
            "run `aeos up` as root or from the systemd unit in config/systemd/",
        ),
    }
}

/// The kernel keeps real-time threads to `sched_rt_runtime_us` of every period.
fn realtime_runtime() -> Finding {
    const WHAT: &str = "RT runtime limit";
    let read = |name: &str| {
        std::fs::read_to_string(format!("/proc/sys/kernel/{name}"))
            .ok()
            .and_then(|s| s.trim().parse::<i64>().ok())
    };
    match (read("sched_rt_runtime_us"), read("sched_rt_period_us")) {
        (Some(-1), _) => Finding::warn(
            WHAT,
            "unlimited (-1): a runaway real-time thread can freeze the machine",
            "`sysctl -w kernel.sched_rt_runtime_us=950000` keeps 5 % for the rest",
        ),
        (Some(runtime), Some(period)) if period > 0 => {
            let share = runtime as f64 / period as f64;
            let found = format!(
                "{runtime} us of every {period} us ({:.0} %) for real-time threads",
                share * 100.0
            );
            if share < 0.9 {
                Finding::warn(
                    WHAT,
                    found,
                    "`sysctl -w kernel.sched_rt_runtime_us=950000`: the pipeline's real-time stages are throttled below 90 %",
                )
            } else {
                Finding::ok(WHAT, found)
            }
        }
        _ => Finding::warn(
            WHAT,
            "cannot read /proc/sys/kernel/sched_rt_*",
            "check that /proc is mounted",
        ),
    }
}

fn udp_receive_buffer(asked: usize) -> Finding {
    const WHAT: &str = "UDP receive buffer";
    let read = |name: &str| {
        std::fs::read_to_string(format!("/proc/sys/net/core/{name}"))
            .ok()
            .and_then(|s| s.trim().parse::<usize>().ok())
    };
    let Some(max) = read("rmem_max") else {
        return Finding::warn(
            WHAT,
            "cannot read /proc/sys/net/core/rmem_max",
            "check that /proc is mounted",
        );
    };
    let found = format!(
        "net.core.rmem_max {max} bytes; [livox] receive_buffer_bytes asks {asked} (default {})",
        read("rmem_default").map_or("?".to_string(), |d| d.to_string())
    );
    if max < asked {
        Finding::fail(
            WHAT,
            found,
            format!(
                "`sysctl -w net.core.rmem_max={asked}` (and in /etc/sysctl.d/ to keep it): \
                 the Mid-360's datagrams are dropped whenever the driver is late"
            ),
        )
    } else {
        Finding::ok(WHAT, found)
    }
}

fn iceoryx2_config() -> Finding {
    const WHAT: &str = "iceoryx2 config";
    let bus = aeos_bus::BusConfig::from_env();
    match &bus.iceoryx2_config {
        None => Finding::warn(
            WHAT,
            "none found: iceoryx2's built-in defaults (no cleanup of dead processes' resources)",
            "run from the checkout (config/iceoryx2.toml) or set AEOS_ICEORYX2_CONFIG",
        ),
        Some(path) => match std::fs::read_to_string(path) {
            Err(e) => Finding::fail(
                WHAT,
                format!("{}: {e}", path.display()),
                "point AEOS_ICEORYX2_CONFIG at a readable file",
            ),
            Ok(text) => match text.parse::<toml::Table>() {
                Err(e) => Finding::fail(
                    WHAT,
                    format!("{} is not TOML: {e}", path.display()),
                    "restore it from config/iceoryx2.toml",
                ),
                Ok(_) => Finding::ok(
                    WHAT,
                    format!("{} (domain {:?})", path.display(), bus.domain),
                ),
            },
        },
    }
}

/// The rotor's port: there, and readable and writable by this user. Missing is a failure
/// only when `[[services]]` runs the rotor link.
fn serial_port(path: &Path, rotor_listed: bool) -> Finding {
    const WHAT: &str = "rotor serial port";
    let shown = path.display();
    if !path.exists() {
        let found = format!("{shown} does not exist ([rotor] port)");
        let fix =
            "plug in the rotor's microcontroller, or set [rotor] port (`ls /dev/serial/by-id/`)";
        return if rotor_listed {
            Finding::fail(WHAT, found, fix)
        } else {
            Finding::warn(
                WHAT,
                format!("{found}; the rotor service is not in [[services]]"),
                fix,
            )
        };
    }
    let Ok(c_path) = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()) else {
        return Finding::fail(
            WHAT,
            format!("{shown} is not a valid path"),
            "set [rotor] port",
        );
    };
    // SAFETY: a valid NUL-terminated path.
    if unsafe { libc::access(c_path.as_ptr(), libc::R_OK | libc::W_OK) } != 0 {
        return Finding::fail(
            WHAT,
            format!("{shown}: {}", std::io::Error::last_os_error()),
            "add the user to the port's group (`sudo usermod -aG dialout $USER`, then log in again), \
             or a udev rule giving it MODE=\"0660\" and that group",
        );
    }
    Finding::ok(WHAT, format!("{shown} is readable and writable"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::doctor::Verdict;

    #[test]
    fn a_missing_shared_memory_mount_fails_with_a_fix() {
        let finding = shared_memory(Path::new("/nonexistent/shm"));
        assert_eq!(finding.verdict, Verdict::Fail);
        assert!(finding.fix.is_some_and(|f| f.contains("tmpfs")));
    }

    #[test]
    fn cpu_idle_says_what_holds_idle_cores_awake() {
        let off = cpu_idle(-1, 50);
        assert_eq!(off.verdict, Verdict::Ok);
        assert!(off.found.contains("left alone"), "{}", off.found);
        use crate::supervisor::wake_latency::WakeLatencyState;
        for priority in [0, 50] {
            let held = cpu_idle(0, priority);
            let realtime = crate::supervisor::realtime::stages_would_run_realtime(priority);
            let expected = match crate::supervisor::CpuWakeLatency::probe(0, realtime) {
                WakeLatencyState::Polled(_) => "polls",
                WakeLatencyState::Halting => "which polling them needs",
                WakeLatencyState::Refused => "cannot be held",
                _ => "held to 0 us",
            };
            assert!(held.found.contains(expected), "{}", held.found);
        }
    }

    #[test]
    fn a_missing_serial_port_fails_only_when_the_rotor_runs() {
        let missing = Path::new("/dev/aeos-no-such-port");
        assert_eq!(serial_port(missing, true).verdict, Verdict::Fail);
        assert_eq!(serial_port(missing, false).verdict, Verdict::Warn);
        assert_eq!(
            serial_port(Path::new("/dev/null"), true).verdict,
            Verdict::Ok
        );
    }

    #[test]
    fn a_buffer_larger_than_the_kernel_allows_fails() {
        let finding = udp_receive_buffer(usize::MAX);
        assert!(finding.verdict == Verdict::Fail || finding.found.contains("cannot read"));
        let finding = udp_receive_buffer(1);
        assert!(finding.verdict == Verdict::Ok || finding.found.contains("cannot read"));
    }
}
