//! Directories only this user controls: where the bus puts what another local user must
//! not be able to replace or pre-create (the copy transport's sockets, the domain's owner
//! lock).

use std::io;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::Path;

/// This process's effective user id.
pub fn own_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// Creates `dir` readable and writable by this user alone, or checks that the one already
/// there is so: a directory another user owns or may write to (they could have put a
/// socket of their own in it) is refused, with its owner and mode named.
pub fn own_private_dir(dir: &Path) -> io::Result<()> {
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => return Ok(()),
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(e),
    }
    let meta = std::fs::symlink_metadata(dir)?;
    let own = own_uid();
    let mode = meta.permissions().mode() & 0o7777;
    if !meta.is_dir() || meta.uid() != own || mode & 0o077 != 0 {
        return Err(io::Error::new(
            io::ErrorKind::PermissionDenied,
            format!(
                "{} is {} of uid {} with mode {mode:o}: only a directory of uid {own} with mode 700 is trusted; remove it",
                dir.display(),
                if meta.is_dir() { "a directory" } else { "not a directory" },
                meta.uid()
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_private_directory_of_this_user_is_trusted() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("uds");
        own_private_dir(&dir).unwrap();
        let mode = std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        own_private_dir(&dir).unwrap();
        // Another user could write into it: refused.
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        let err = own_private_dir(&dir).unwrap_err().to_string();
        assert!(
            err.contains("mode 777") && err.contains("remove it"),
            "{err}"
        );
        // A symbolic link in its place: refused, not followed.
        let link = root.path().join("link");
        std::os::unix::fs::symlink(root.path(), &link).unwrap();
        let err = own_private_dir(&link).unwrap_err().to_string();
        assert!(err.contains("not a directory"), "{err}");
    }
}
