//! Whether this process may put a task on SCHED_FIFO at a priority: tried on the calling
//! thread and put back, so that nothing is left changed.

/// `Ok` when SCHED_FIFO at `priority` is permitted here, else the system's refusal.
pub fn fifo_permitted(priority: i32) -> std::io::Result<()> {
    // SAFETY: plain syscalls on the calling thread with valid parameters.
    let before = unsafe { libc::sched_getscheduler(0) };
    let mut before_param = libc::sched_param { sched_priority: 0 };
    // SAFETY: as above; `before_param` outlives the call.
    unsafe { libc::sched_getparam(0, &mut before_param) };
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: as above; `param` outlives the call.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: as above.
    unsafe { libc::sched_setscheduler(0, before.max(0), &before_param) };
    Ok(())
}

/// Whether the stages will run on SCHED_FIFO at `priority` (0: never), without a word.
pub fn stages_would_run_realtime(priority: u8) -> bool {
    priority > 0 && fifo_permitted(i32::from(priority)).is_ok()
}

/// Whether the configured priority can be used, with a warning naming the fix when not.
pub fn stages_may_run_realtime(priority: u8) -> bool {
    if priority == 0 {
        return false;
    }
    match fifo_permitted(i32::from(priority)) {
        Ok(()) => {
            tracing::info!(
                "stages and drivers on SCHED_FIFO {priority} ([supervisor] realtime_priority)"
            );
            true
        }
        Err(e) => {
            tracing::warn!(
                "[supervisor] realtime_priority = {priority}: SCHED_FIFO not permitted ({e}); the \
                 stages run at normal priority. `aeos doctor` says how to allow it, or set \
                 realtime_priority = 0 to silence this"
            );
            false
        }
    }
}
