//! This user's own place for the bus. Every name a domain uses in a place other users can
//! write to (the prefix of its files in `/dev/shm`, the directory of its sockets, its owner
//! lock, iceoryx2's node files) carries a random key that this user keeps in a private file
//! and renews at every boot. Another local user cannot know the names before this user's
//! first start of the boot, so cannot pre-create one to block the start or to listen in;
//! what they can see afterwards is in a directory of mode 700 or in files of mode 600.
//!
//! The key lives in `$AEOS_STATE_DIR`, else `$XDG_RUNTIME_DIR/aeos`, else
//! `$HOME/.local/state/aeos`, else (for root) `/run/aeos`: places no other user can write.
//! All processes of one user find the same key there, so they share their domains.

use std::io::{Read, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::private_dir::{own_private_dir, own_uid};
use crate::BusError;

/// Overrides where this user's bus key is kept.
pub const ENV_STATE_DIR: &str = "AEOS_STATE_DIR";

const KEY_HEX_LEN: usize = 16;

/// Where this user's domains keep their names.
#[derive(Debug)]
pub struct UserSpace {
    key: String,
    dir: PathBuf,
}

impl UserSpace {
    /// The prefix of every shared-memory file of `domain`: `a`, 12 hex digits of the SHA-1
    /// of the key and the domain, `_`. Of fixed length, because iceoryx2 puts the prefix in
    /// the path of a Unix socket too, whose length is bounded (108 bytes).
    pub fn prefix(&self, domain: &str) -> String {
        prefix_of(&self.key, domain)
    }

    /// `/tmp/aeos-<key>`: this user's directory of mode 700.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where iceoryx2 keeps its node and service files and event sockets (its default,
    /// `/tmp/iceoryx2`, is one place for every user): the directory itself, to keep socket
    /// paths short.
    pub fn iceoryx2_root(&self) -> PathBuf {
        self.dir.clone()
    }

    /// The directory of `domain`'s copy-transport sockets.
    pub fn socket_dir(&self, domain: &str) -> PathBuf {
        self.dir.join(format!("uds-{domain}"))
    }

    /// The file whose lock says which process owns `domain`.
    pub fn owner_lock(&self, domain: &str) -> PathBuf {
        self.dir.join(format!("{domain}.owner"))
    }
}

/// The prefix of `domain`'s shared-memory files for the user of `key` ([`UserSpace::prefix`]).
pub fn prefix_of(key: &str, domain: &str) -> String {
    let digest = sha1_smol::Sha1::from(format!("{key}/{domain}"))
        .digest()
        .to_string();
    format!("a{}_", &digest[..12])
}

static SPACE: OnceLock<Result<UserSpace, String>> = OnceLock::new();

/// This process's user space, found (or made) once.
pub fn user_space() -> Result<&'static UserSpace, BusError> {
    SPACE
        .get_or_init(|| resolve().map_err(|e| e.to_string()))
        .as_ref()
        .map_err(|reason| BusError::UserSpace {
            reason: reason.clone(),
        })
}

fn state_dir() -> std::io::Result<PathBuf> {
    let var = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
    if let Some(dir) = var(ENV_STATE_DIR) {
        return Ok(PathBuf::from(dir));
    }
    if let Some(dir) = var("XDG_RUNTIME_DIR") {
        return Ok(PathBuf::from(dir).join("aeos"));
    }
    if let Some(home) = var("HOME") {
        return Ok(PathBuf::from(home).join(".local/state/aeos"));
    }
    if own_uid() == 0 {
        return Ok(PathBuf::from("/run/aeos"));
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::NotFound,
        format!("no place for this user's bus key: set {ENV_STATE_DIR}, XDG_RUNTIME_DIR or HOME"),
    ))
}

fn resolve() -> std::io::Result<UserSpace> {
    let state = state_dir()?;
    let context = |what: &str, path: &Path, e: std::io::Error| {
        std::io::Error::new(e.kind(), format!("{what} {}: {e}", path.display()))
    };
    if let Some(parent) = state.parent() {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(parent)
            .map_err(|e| context("cannot create", parent, e))?;
    }
    own_private_dir(&state).map_err(|e| context("the bus key's directory", &state, e))?;
    let lock_path = state.join("bus.lock");
    let lock = private_file(&lock_path, true).map_err(|e| context("cannot open", &lock_path, e))?;
    // SAFETY: flock on a descriptor this function owns; blocking, so that two first starts
    // agree on one key.
    if unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(&lock), libc::LOCK_EX) } != 0 {
        let e = std::io::Error::last_os_error();
        return Err(context("cannot lock", &lock_path, e));
    }
    let boot = boot_id();
    let key_path = state.join("bus.key");
    let mut key = match read_key(&key_path, &boot) {
        Ok(Some(key)) => key,
        Ok(None) => new_key(&key_path, &boot)?,
        Err(e) => return Err(context("the bus key", &key_path, e)),
    };
    let mut dir = PathBuf::from(format!("/tmp/aeos-{key}"));
    if let Err(e) = own_private_dir(&dir) {
        // Someone who saw the name earlier this boot made it theirs: none of this user's
        // processes can be using it, so take a new key.
        tracing::warn!("{e}: taking a new bus key");
        key = new_key(&key_path, &boot)?;
        dir = PathBuf::from(format!("/tmp/aeos-{key}"));
        own_private_dir(&dir).map_err(|e| context("this user's bus directory", &dir, e))?;
    }
    Ok(UserSpace { key, dir })
}

fn boot_id() -> String {
    std::fs::read_to_string("/proc/sys/kernel/random/boot_id")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown-boot".to_string())
}

fn private_file(path: &Path, create: bool) -> std::io::Result<std::fs::File> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(create)
        .create(create)
        .truncate(false)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)?;
    let meta = file.metadata()?;
    let mode = meta.permissions().mode() & 0o777;
    if meta.uid() != own_uid() || mode & 0o077 != 0 {
        return Err(std::io::Error::new(
            std::io::ErrorKind::PermissionDenied,
            format!(
                "belongs to uid {} with mode {mode:o}: only a file of uid {} with mode 600 is trusted; remove it",
                meta.uid(),
                own_uid()
            ),
        ));
    }
    Ok(file)
}

/// The key kept for this boot, or None when there is none yet (or it is of an earlier boot).
fn read_key(path: &Path, boot: &str) -> std::io::Result<Option<String>> {
    let mut file = match private_file(path, false) {
        Ok(file) => file,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e),
    };
    let mut text = String::new();
    file.read_to_string(&mut text)?;
    let mut fields = text.split_whitespace();
    let key_ok = |k: &str| k.len() == KEY_HEX_LEN && k.bytes().all(|b| b.is_ascii_hexdigit());
    match (fields.next(), fields.next()) {
        (Some(b), Some(k)) if b == boot && key_ok(k) => Ok(Some(k.to_string())),
        _ => Ok(None),
    }
}

fn new_key(path: &Path, boot: &str) -> std::io::Result<String> {
    let mut bytes = [0u8; KEY_HEX_LEN / 2];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    let key: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    let temporary = path.with_extension(format!("key.{}", std::process::id()));
    let _ = std::fs::remove_file(&temporary);
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&temporary)?;
    file.write_all(format!("{boot} {key}\n").as_bytes())?;
    file.sync_all()?;
    std::fs::rename(&temporary, path)?;
    Ok(key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_key_is_kept_for_the_boot_and_renewed_for_another() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bus.key");
        assert_eq!(read_key(&path, "boot-a").unwrap(), None);
        let key = new_key(&path, "boot-a").unwrap();
        assert_eq!(key.len(), KEY_HEX_LEN);
        assert_eq!(read_key(&path, "boot-a").unwrap(), Some(key.clone()));
        assert_eq!(read_key(&path, "boot-b").unwrap(), None, "a new boot");
        assert_ne!(new_key(&path, "boot-b").unwrap(), key);
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        // A key others may read is not a secret: refused, named.
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        let err = read_key(&path, "boot-b").unwrap_err().to_string();
        assert!(err.contains("mode 644"), "{err}");
    }

    #[test]
    fn names_differ_by_domain_and_sit_in_the_private_directory() {
        let space = UserSpace {
            key: "0123456789abcdef".into(),
            dir: PathBuf::from("/tmp/aeos-0123456789abcdef"),
        };
        assert_eq!(space.prefix("x").len(), 14);
        assert_ne!(space.prefix("a"), space.prefix("b"));
        assert_ne!(space.socket_dir("a"), space.socket_dir("b"));
        assert!(space.owner_lock("a").starts_with(space.dir()));
        assert!(space.iceoryx2_root().starts_with(space.dir()));
    }
}
