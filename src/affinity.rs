//! Which cores a thread may run on (`sched_setaffinity`).

use anyhow::Context;

/// The cores the calling thread may run on, lowest first.
pub fn allowed_cpus() -> anyhow::Result<Vec<usize>> {
    // SAFETY: a zeroed cpu_set_t is the empty set, filled in by the call.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: pid 0 is this thread; the set is valid and of the size passed.
    let rc =
        unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        return Err(std::io::Error::last_os_error()).context("cannot read this thread's cores");
    }
    // SAFETY: cpu < CPU_SETSIZE, inside the set.
    Ok((0..libc::CPU_SETSIZE as usize)
        .filter(|&cpu| unsafe { libc::CPU_ISSET(cpu, &set) })
        .collect())
}

/// Pins the calling thread (and what it forks from now on) to `cpus`.
pub fn pin_this_thread(cpus: &[usize]) -> anyhow::Result<()> {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes inside it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &cpu in cpus {
        if cpu >= libc::CPU_SETSIZE as usize {
            anyhow::bail!("{cpu} is not a core number");
        }
        // SAFETY: cpu < CPU_SETSIZE.
        unsafe { libc::CPU_SET(cpu, &mut set) };
    }
    // SAFETY: pid 0 is this thread; the set is valid.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if rc != 0 {
        return Err(std::io::Error::last_os_error())
            .with_context(|| format!("cannot pin to cores {cpus:?}"));
    }
    Ok(())
}

/// Pins each thread of the current rayon pool to its own core of those it may run on
/// (thread `i` to the `i`-th, cyclically), so that the two halves of a `rayon::join` run
/// at once: left to itself the scheduler often wakes the helper on its waker's core, where
/// it waits. Returns the cores in thread order, or nothing when only one core is allowed.
pub fn pin_pool_threads() -> anyhow::Result<Vec<usize>> {
    let allowed = allowed_cpus()?;
    if allowed.len() < 2 {
        return Ok(Vec::new());
    }
    rayon::broadcast(|context| {
        let cpu = allowed[context.index() % allowed.len()];
        pin_this_thread(&[cpu]).map(|()| cpu)
    })
    .into_iter()
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_pool_thread_gets_its_own_core() -> anyhow::Result<()> {
        let allowed = allowed_cpus()?;
        assert!(!allowed.is_empty());
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
        let (pinned, seen) = pool.install(|| -> anyhow::Result<_> {
            let pinned = pin_pool_threads()?;
            let seen: Vec<Vec<usize>> = rayon::broadcast(|_| allowed_cpus())
                .into_iter()
                .collect::<anyhow::Result<_>>()?;
            Ok((pinned, seen))
        })?;
        if allowed.len() < 2 {
            assert!(pinned.is_empty());
            return Ok(());
        }
        assert_eq!(pinned, vec![allowed[0], allowed[1]]);
        assert_eq!(seen, vec![vec![allowed[0]], vec![allowed[1]]]);
        Ok(())
    }

    #[test]
    fn a_core_past_the_set_is_refused() {
        let error = pin_this_thread(&[libc::CPU_SETSIZE as usize]);
        assert!(error.is_err());
    }
}
