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
    thread_ids: Vec<libc::pid_t>,
}

impl IdlePollers {
    /// A poller on each of `cpus`, each pinned and on SCHED_IDLE when this returns. A
    /// thread that cannot be pinned or put on SCHED_IDLE stops at once (logged): a poller
    /// at normal priority would take time from the stages.
    pub fn start(cpus: &[usize]) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let mut threads = Vec::with_capacity(cpus.len());
        for &cpu in cpus {
            let stop = Arc::clone(&stop);
            let ready = ready_tx.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("idle-poll-{cpu}"))
                .spawn(move || {
                    let placed = crate::affinity::pin_this_thread(&[cpu])
                        .and_then(|()| sched_idle_this_thread().map_err(anyhow::Error::from));
                    if let Err(e) = placed {
                        tracing::warn!("idle poller on core {cpu} not started: {e:#}");
                        let _ = ready.send(None);
                        return;
                    }
                    // SAFETY: a plain syscall without arguments.
                    let _ = ready.send(Some((cpu, unsafe { libc::gettid() })));
                    drop(ready);
                    while !stop.load(Ordering::Relaxed) {
                        std::hint::spin_loop();
                    }
                });
            match spawned {
                Ok(thread) => threads.push(thread),
                Err(e) => tracing::warn!("idle poller on core {cpu} not started: {e}"),
            }
        }
        drop(ready_tx);
        // One word from each thread spawned: where it runs, or that it stopped.
        let (cpus, thread_ids) = ready_rx.iter().take(threads.len()).flatten().unzip();
        Self {
            stop,
            threads,
            cpus,
            thread_ids,
        }
    }

    /// The cores a poller runs on.
    pub fn cpus(&self) -> &[usize] {
        &self.cpus
    }

    /// The pollers' thread ids, in the order of [`cpus`](Self::cpus).
    pub fn thread_ids(&self) -> &[libc::pid_t] {
        &self.thread_ids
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
        let mut placed = pollers.cpus().to_vec();
        placed.sort_unstable();
        assert_eq!(placed, cpus);
        let thread_ids = pollers.thread_ids().to_vec();
        for &tid in &thread_ids {
            // SAFETY: a plain syscall reading another thread's policy.
            assert_eq!(unsafe { libc::sched_getscheduler(tid) }, libc::SCHED_IDLE);
        }
        drop(pollers);
        for tid in thread_ids {
            assert!(!std::path::Path::new(&format!("/proc/self/task/{tid}")).exists());
        }
    }
}
