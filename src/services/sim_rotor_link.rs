//! `[sim] rotor_link`: the simulator's rotor behind the real serial protocol. A simulated
//! MCU (`aeos_rotor::mcu_sim`) runs on one end of a pseudo-terminal whose other end is
//! linked at the configured path for `aeos service rotor` to open; the speeds the MCU
//! receives (and its watchdog's safe speed) are what the simulator's motor is commanded,
//! instead of `control/motor` straight from the bus.

use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use aeos_bus::monotonic_ns;
use aeos_rotor::mcu_sim::{McuSim, McuSimConfig};
use anyhow::Context;
use serialport::{SerialPort, TTYPort};

pub struct SimRotorLink {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    link: PathBuf,
    speeds: Receiver<f64>,
}

impl SimRotorLink {
    /// Opens the pseudo-terminal, links its device at `link` (replacing only an old link)
    /// and starts the MCU.
    pub fn start(link: &Path) -> anyhow::Result<Self> {
        let (mut mcu_end, host_end) = TTYPort::pair().context("sim: a pseudo-terminal pair")?;
        let device = host_end
            .name()
            .context("sim: the pseudo-terminal has no device name")?;
        if link
            .symlink_metadata()
            .is_ok_and(|m| m.file_type().is_symlink())
        {
            std::fs::remove_file(link)
                .with_context(|| format!("sim: removing the old {}", link.display()))?;
        }
        std::os::unix::fs::symlink(&device, link)
            .with_context(|| format!("sim: linking {} to {device}", link.display()))?;
        mcu_end.set_timeout(Duration::from_millis(1))?;
        // Processes started later (the pipeline's) must not keep the terminal alive.
        for fd in [mcu_end.as_raw_fd(), host_end.as_raw_fd()] {
            // SAFETY: fcntl on descriptors these two ports own and keep open.
            unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) };
        }
        let stop = Arc::new(AtomicBool::new(false));
        let (send, speeds) = channel();
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("sim-mcu".into())
            .spawn(move || {
                // The pair's own host end keeps the terminal alive until the service opens it.
                let _host_end = host_end;
                let mut mcu = McuSim::new(McuSimConfig::default(), monotonic_ns());
                let mut target = None;
                aeos_rotor::mcu_port::serve(&mut mcu_end, &mut mcu, &flag, |mcu| {
                    // Until the first command the simulator keeps its initial speed.
                    let speed = mcu.motor().target();
                    if mcu.counters().commands > 0 && target != Some(speed) {
                        target = Some(speed);
                        return send.send(speed).is_ok();
                    }
                    true
                });
            })
            .context("sim: starting the MCU thread")?;
        tracing::info!("sim: rotor MCU on {device}, linked at {}", link.display());
        Ok(Self {
            stop,
            thread: Some(thread),
            link: link.to_path_buf(),
            speeds,
        })
    }

    /// The newest speed the MCU set since the last call.
    pub fn latest_speed(&self) -> Option<f64> {
        self.speeds.try_iter().last()
    }
}

impl Drop for SimRotorLink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        let _ = std::fs::remove_file(&self.link);
    }
}
