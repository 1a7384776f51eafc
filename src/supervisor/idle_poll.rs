//! Idle CPUs kept polling from user space, for kernels that cannot do it themselves.
//!
//! A PM QoS request of 0 us makes the kernel's cpuidle governor poll instead of halting. A
//! kernel without a cpuidle driver (`/sys/devices/system/cpu/cpuidle/current_driver` reads
//! `none`, as in Firecracker guests) ignores the request and always halts an idle CPU. In a
//! virtual machine a halt hands the vCPU back to the host, and the next scan's stages then
//! wait for the vCPU to be scheduled again and run on cold caches. There, one thread per
//! core does what the kernel's poll state does: it spins, on SCHED_IDLE, so that any other
//! task that wakes takes the core at once.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

const CPUIDLE_DRIVER: &str = "/sys/devices/system/cpu/cpuidle/current_driver";

/// Whether the kernel has no cpuidle driver, so that idle CPUs halt whatever PM QoS asks.
pub fn kernel_always_halts() -> bool {
    cpuidle_driver_is_missing(std::fs::read_to_string(CPUIDLE_DRIVER).ok().as_deref())
}

/// The rule on the driver file's text (`None`: no such file, no cpuidle at all).
fn cpuidle_driver_is_missing(driver: Option<&str>) -> bool {
    driver.is_none_or(|name| matches!(name.trim(), "" | "none"))
}

/// One SCHED_IDLE spinning thread per core, stopped and joined when dropped.
#[derive(Debug)]
pub struct IdlePollers {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    cpus: Vec<usize>,
}

impl IdlePollers {
    /// A poller on each of `cpus`. A thread that cannot be pinned or put on SCHED_IDLE
    /// stops at once (logged): a poller at normal priority would take time from the stages.
    pub fn start(cpus: &[usize]) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::with_capacity(cpus.len());
        let mut started = Vec::with_capacity(cpus.len());
        for &cpu in cpus {
            let stop = Arc::clone(&stop);
            let spawned = std::thread::Builder::new()
                .name(format!("idle-poll-{cpu}"))
                .spawn(move || {
                    if let Err(e) = crate::affinity::pin_this_thread(&[cpu])
                        .and_then(|()| sched_idle_this_thread().map_err(anyhow::Error::from))
                    {
                        tracing::warn!("idle poller on core {cpu} not started: {e:#}");
                        return;
                    }
                    while !stop.load(Ordering::Relaxed) {
                        std::hint::spin_loop();
                    }
                });
            match spawned {
                Ok(thread) => {
                    threads.push(thread);
                    started.push(cpu);
                }
                Err(e) => tracing::warn!("idle poller on core {cpu} not started: {e}"),
            }
        }
        Self {
            stop,
            threads,
            cpus: started,
        }
    }

    /// The cores a poller was started on.
    pub fn cpus(&self) -> &[usize] {
        &self.cpus
    }
}

impl Drop for IdlePollers {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

/// Puts the calling thread on SCHED_IDLE: it runs only when nothing else wants the core,
/// and a waking task of any other policy preempts it.
fn sched_idle_this_thread() -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: a plain syscall on the calling thread; `param` outlives it.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kernel_without_a_cpuidle_driver_always_halts() {
        assert!(cpuidle_driver_is_missing(None));
        assert!(cpuidle_driver_is_missing(Some("none\n")));
        assert!(cpuidle_driver_is_missing(Some("")));
        assert!(!cpuidle_driver_is_missing(Some("haltpoll\n")));
        assert!(!cpuidle_driver_is_missing(Some("intel_idle\n")));
    }

    /// The pollers run on SCHED_IDLE on their own cores, and dropping them stops them.
    #[test]
    fn pollers_spin_on_sched_idle_and_stop_when_dropped() {
        let cpus = crate::affinity::allowed_cpus().expect("this thread's cores");
        let pollers = IdlePollers::start(&cpus);
        assert_eq!(pollers.cpus(), cpus.as_slice());
        let sched_idle_pollers = || {
            std::fs::read_dir("/proc/self/task")
                .expect("this process's threads")
                .filter_map(|entry| {
                    let tid: i32 = entry.ok()?.file_name().to_str()?.parse().ok()?;
                    let name =
                        std::fs::read_to_string(format!("/proc/self/task/{tid}/comm")).ok()?;
                    // SAFETY: a plain syscall reading another thread's policy.
                    let policy = unsafe { libc::sched_getscheduler(tid) };
                    (name.starts_with("idle-poll-") && policy == libc::SCHED_IDLE).then_some(tid)
                })
                .count()
        };
        // Each poller sets its own policy as it starts.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while sched_idle_pollers() < cpus.len() && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert_eq!(sched_idle_pollers(), cpus.len());
        drop(pollers);
        let left = std::fs::read_dir("/proc/self/task")
            .expect("this process's threads")
            .filter_map(|entry| {
                let tid = entry.ok()?.file_name();
                std::fs::read_to_string(format!("/proc/self/task/{}/comm", tid.to_str()?)).ok()
            })
            .filter(|name| name.starts_with("idle-poll-"))
            .count();
        assert_eq!(left, 0);
    }
}
