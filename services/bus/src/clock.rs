pub use aeos_types::monotonic_ns;

/// Sleeps until `CLOCK_MONOTONIC` reaches `deadline_ns` (an absolute time: no drift
/// accumulates over a long schedule). Returns at once for a deadline in the past.
pub fn sleep_until(deadline_ns: u64) {
    let request = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: a valid timespec; the remaining-time pointer may be null with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &request,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}
