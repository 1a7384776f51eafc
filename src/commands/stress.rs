//! What `aeos bench stress` does to the machine around a latency run: pin to cores, load
//! them with CPU and memory hogs, and put the pipeline on SCHED_FIFO where permitted.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

#[derive(Debug, Clone, Args)]
pub struct StressArgs {
    /// Cores the pipeline (and the hogs) run on, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0,1")]
    pub cpus: Vec<usize>,
    /// CPU hogs on those cores (busy loops); with any, one memory hog streams 64 MiB too.
    #[arg(long, default_value_t = 2)]
    pub load: usize,
    /// Run the pipeline's processes on SCHED_FIFO (priority 50); a warning where not permitted.
    #[arg(long)]
    pub rt: bool,
}

/// What was applied, for the report.
#[derive(Debug, Clone, Serialize)]
pub struct StressApplied {
    pub cpus: Vec<usize>,
    pub cpu_hogs: usize,
    pub memory_hogs: usize,
    pub realtime: bool,
}

pub struct Stress {
    stop: Arc<AtomicBool>,
    hogs: Vec<JoinHandle<()>>,
    /// This thread's scheduling before `--rt`, put back by [`Stress::stop`]: a second run
    /// in the same process (`--scenes`, `--transport both`) would otherwise spawn its hogs
    /// on SCHED_FIFO, where their busy loops starve the machine.
    before: (i32, libc::sched_param),
    pub applied: StressApplied,
}

impl Stress {
    /// Pins this process (its children inherit it), starts the hogs at normal priority, then
    /// raises this thread, which forks the pipeline, to SCHED_FIFO when asked.
    pub fn start(args: &StressArgs) -> anyhow::Result<Self> {
        crate::affinity::pin_this_thread(&args.cpus).context("--cpus")?;
        let stop = Arc::new(AtomicBool::new(false));
        let mut hogs = Vec::new();
        for _ in 0..args.load {
            let stop = stop.clone();
            hogs.push(std::thread::spawn(move || cpu_hog(&stop)));
        }
        let memory_hogs = usize::from(args.load > 0);
        if memory_hogs > 0 {
            let stop = stop.clone();
            hogs.push(std::thread::spawn(move || memory_hog(&stop)));
        }
        let mut before_param = libc::sched_param { sched_priority: 0 };
        // SAFETY: plain syscalls on this thread; `before_param` outlives the call.
        let before_policy = unsafe {
            libc::sched_getparam(0, &mut before_param);
            libc::sched_getscheduler(0)
        };
        let realtime = args.rt && set_fifo(50);
        Ok(Self {
            stop,
            hogs,
            before: (before_policy.max(0), before_param),
            applied: StressApplied {
                cpus: args.cpus.clone(),
                cpu_hogs: args.load,
                memory_hogs,
                realtime,
            },
        })
    }

    pub fn stop(self) {
        self.stop.store(true, Ordering::Relaxed);
        for hog in self.hogs {
            let _ = hog.join();
        }
        let (policy, param) = self.before;
        // SAFETY: this thread, back to the policy and parameters read at the start.
        unsafe { libc::sched_setscheduler(0, policy, &param) };
    }
}

fn set_fifo(priority: i32) -> bool {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pid 0 is this thread; param is valid.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc != 0 {
        tracing::warn!(
            "--rt: SCHED_FIFO not permitted here ({}); the pipeline runs at normal priority",
            std::io::Error::last_os_error()
        );
        return false;
    }
    true
}

fn cpu_hog(stop: &AtomicBool) {
    let mut x = 1u64;
    while !stop.load(Ordering::Relaxed) {
        for _ in 0..10_000 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
    }
}

/// Streams a 64 MiB buffer, evicting the pipeline's data from the shared caches.
fn memory_hog(stop: &AtomicBool) {
    let mut buffer = vec![0u64; 8 << 20];
    let mut round = 0u64;
    while !stop.load(Ordering::Relaxed) {
        for (i, v) in buffer.iter_mut().enumerate().step_by(8) {
            *v = v.wrapping_add(i as u64 ^ round);
        }
        round += 1;
        std::hint::black_box(&buffer);
    }
}
