//! One pipeline per domain. The supervisor (of `aeos up`, `aeos fly` and `aeos bench
//! latency`) holds an exclusive lock on the domain's owner file for as long as it runs; a
//! second supervisor in the same domain is refused with the first one's pid. The services
//! do not take the lock, so a restarted service comes straight back, and the kernel drops
//! the lock with its holder, however it ends.

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::PathBuf;

use anyhow::Context;

/// The held lock; dropping it gives the domain up.
pub struct DomainOwner {
    _file: File,
}

/// `<domain>.owner` in this user's private directory ([`aeos_bus::user_space`]).
fn owner_path(domain: &str) -> anyhow::Result<PathBuf> {
    let space = aeos_bus::user_space::user_space()
        .with_context(|| format!("domain {domain}: the owner lock's directory"))?;
    Ok(space.owner_lock(domain))
}

impl DomainOwner {
    pub fn claim(domain: &str) -> anyhow::Result<Self> {
        let path = owner_path(domain)?;
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&path)
            .with_context(|| format!("domain {domain}: cannot open {}", path.display()))?;
        // SAFETY: flock on a descriptor this function owns.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let error = std::io::Error::last_os_error();
            if error.kind() != std::io::ErrorKind::WouldBlock {
                return Err(error)
                    .with_context(|| format!("domain {domain}: cannot lock {}", path.display()));
            }
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            anyhow::bail!(
                "domain {domain} already has a pipeline (pid {}, {}): two in one domain would mix each other's data; stop it, or run this one in another domain (AEOS_DOMAIN=...)",
                holder.trim(),
                path.display()
            );
        }
        let mine = format!("{}\n", std::process::id());
        file.set_len(0)
            .and_then(|()| file.rewind())
            .and_then(|()| file.write_all(mine.as_bytes()))
            .with_context(|| format!("domain {domain}: cannot write {}", path.display()))?;
        Ok(Self { _file: file })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_owner_of_a_domain_is_refused_and_the_first_named() {
        let domain = format!("owner_test_{}", std::process::id());
        let first = DomainOwner::claim(&domain).expect("first");
        let err = format!("{:#}", DomainOwner::claim(&domain).err().expect("refused"));
        assert!(
            err.contains(&format!("pid {}", std::process::id()))
                && err.contains("already has a pipeline"),
            "{err}"
        );
        DomainOwner::claim(&format!("{domain}_other")).expect("another domain is free");
        drop(first);
        DomainOwner::claim(&domain).expect("free again once the first is gone");
    }
}
