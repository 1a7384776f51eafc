//! The simulated MCU in real time on a byte stream (the device end of a pseudo-terminal):
//! what arrives is fed to it, what it sends is written, until told to stop.

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use aeos_types::monotonic_ns;

use crate::mcu_sim::McuSim;

/// Runs `mcu` on `port` (whose read timeout paces the loop) until `stop` is set or
/// `after_turn` returns false. `after_turn` sees the MCU after every turn.
pub fn serve<P: Read + Write>(
    port: &mut P,
    mcu: &mut McuSim,
    stop: &AtomicBool,
    mut after_turn: impl FnMut(&mut McuSim) -> bool,
) {
    let (mut buf, mut out) = ([0u8; 512], Vec::with_capacity(512));
    while !stop.load(Ordering::Relaxed) {
        let n = match port.read(&mut buf) {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => 0,
            Err(_) => {
                std::thread::sleep(Duration::from_millis(1));
                0
            }
        };
        let now = monotonic_ns();
        out.clear();
        if n > 0 {
            mcu.receive(&buf[..n], now, &mut out);
        }
        mcu.step(now, &mut out);
        if !out.is_empty() && port.write_all(&out).is_err() {
            std::thread::sleep(Duration::from_millis(1));
        }
        if !after_turn(mcu) {
            return;
        }
    }
}
