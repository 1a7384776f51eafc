//! Where a command writes its results (`--out`, `--report`). It must be this user's and not
//! writable by every user: otherwise another user could plant a link in it that turns a write
//! onto some other file. And it must be new, empty, or an earlier output of aeos (marked by
//! [`MARKER`], or holding files aeos writes), so that `--out ~` cannot overwrite what aeos
//! did not write.

use std::os::unix::fs::MetadataExt;
use std::path::Path;

/// The file that marks a directory as aeos's output.
pub const MARKER: &str = ".aeos-output";

/// Files at the top of an output directory of an earlier aeos, written before [`MARKER`].
const EARLIER_OUTPUTS: [&str; 8] = [
    "summary.json",
    "flight.mcap",
    "estimate.tum",
    "report.md",
    "eval.md",
    "train.csv",
    "checkpoint.bin",
    "policies.json",
];

/// Creates `dir` (with its parents) or checks the one there, and marks it as aeos's.
pub fn prepare(dir: &Path, flag: &str) -> anyhow::Result<()> {
    let shown = dir.display();
    let own = aeos_bus::private_dir::own_uid();
    if let Ok(link) = std::fs::symlink_metadata(dir) {
        if link.file_type().is_symlink() && link.uid() != own {
            anyhow::bail!(
                "{flag} {shown}: a symbolic link of uid {}, not of this user (uid {own}); choose a directory of your own",
                link.uid()
            );
        }
    }
    let existed = dir.exists();
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("{flag} {shown}: cannot create: {e}"))?;
    let meta = std::fs::metadata(dir).map_err(|e| anyhow::anyhow!("{flag} {shown}: {e}"))?;
    anyhow::ensure!(meta.is_dir(), "{flag} {shown}: not a directory");
    let mode = meta.mode() & 0o7777;
    anyhow::ensure!(
        meta.uid() == own,
        "{flag} {shown}: belongs to uid {}, not to this user (uid {own}): its owner could replace what is written there; choose a directory of your own",
        meta.uid()
    );
    anyhow::ensure!(
        mode & 0o002 == 0,
        "{flag} {shown}: every user may write into it (mode {mode:o}) and could plant a link there that redirects a write; `chmod o-w` it or choose another"
    );
    let marker = dir.join(MARKER);
    if existed && !marker.exists() {
        let earlier = EARLIER_OUTPUTS.iter().any(|f| dir.join(f).exists());
        let empty = std::fs::read_dir(dir)
            .map_err(|e| anyhow::anyhow!("{flag} {shown}: {e}"))?
            .next()
            .is_none();
        anyhow::ensure!(
            empty || earlier,
            "{flag} {shown}: not empty, and not an output of aeos (no {MARKER}): its files would be overwritten; choose a new or empty directory"
        );
    }
    if !marker.exists() {
        std::fs::write(&marker, "written by aeos\n")
            .map_err(|e| anyhow::anyhow!("{flag} {shown}: cannot write {MARKER}: {e}"))?;
    }
    Ok(())
}

/// Checks a file a command is about to write (`--out flight.mcap`), and creates its
/// parents: a symbolic link there, or a file of another user, is refused rather than written
/// through.
pub fn prepare_file(path: &Path, flag: &str) -> anyhow::Result<()> {
    let shown = path.display();
    let own = aeos_bus::private_dir::own_uid();
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        anyhow::ensure!(
            !meta.file_type().is_symlink(),
            "{flag} {shown}: a symbolic link; refusing to write through it (remove it, or give its target)"
        );
        anyhow::ensure!(
            meta.uid() == own,
            "{flag} {shown}: a file of uid {}, not of this user (uid {own}); refusing to write into it",
            meta.uid()
        );
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| {
            anyhow::anyhow!("{flag} {shown}: cannot create {}: {e}", parent.display())
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    fn err(dir: &Path) -> String {
        format!("{:#}", prepare(dir, "--out").expect_err("refused"))
    }

    #[test]
    fn a_new_directory_is_made_and_marked_and_taken_again() {
        let root = tempfile::tempdir().expect("tempdir");
        let out = root.path().join("a/b");
        prepare(&out, "--out").expect("new");
        assert!(out.join(MARKER).exists());
        std::fs::write(out.join("summary.json"), "{}").expect("write");
        prepare(&out, "--out").expect("an earlier output again");
        let empty = root.path().join("empty");
        std::fs::create_dir(&empty).expect("mkdir");
        prepare(&empty, "--out").expect("an empty directory");
    }

    #[test]
    fn a_directory_of_other_files_is_refused() {
        let root = tempfile::tempdir().expect("tempdir");
        std::fs::write(root.path().join("thesis.tex"), "years of work").expect("write");
        let text = err(root.path());
        assert!(text.contains("not an output of aeos"), "{text}");
        assert!(!root.path().join(MARKER).exists());
        // A directory of aeos's before the marker existed is taken.
        std::fs::write(root.path().join("flight.mcap"), "").expect("write");
        prepare(root.path(), "--out").expect("an earlier output");
    }

    #[test]
    fn a_file_is_not_written_through_a_link() {
        let root = tempfile::tempdir().expect("tempdir");
        let victim = root.path().join("victim");
        std::fs::write(&victim, "keep").expect("write");
        let planted = root.path().join("flight.mcap");
        std::os::unix::fs::symlink(&victim, &planted).expect("symlink");
        let text = format!(
            "{:#}",
            prepare_file(&planted, "--out").expect_err("refused")
        );
        assert!(text.contains("symbolic link"), "{text}");
        prepare_file(&root.path().join("new/flight.mcap"), "--out").expect("a new file");
        assert!(root.path().join("new").is_dir());
    }

    #[test]
    fn a_directory_every_user_may_write_is_refused() {
        let root = tempfile::tempdir().expect("tempdir");
        let out = root.path().join("shared");
        std::fs::create_dir(&out).expect("mkdir");
        std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o1777)).expect("chmod");
        let text = err(&out);
        assert!(text.contains("mode 1777"), "{text}");
    }

    #[test]
    fn a_directory_or_link_of_another_user_is_refused() {
        if aeos_bus::private_dir::own_uid() != 0 {
            eprintln!("skipped: making a file of another user needs root");
            return;
        }
        let nobody = 65534;
        let root = tempfile::tempdir().expect("tempdir");
        let theirs = root.path().join("theirs");
        std::fs::create_dir(&theirs).expect("mkdir");
        std::os::unix::fs::chown(&theirs, Some(nobody), Some(nobody)).expect("chown");
        let text = err(&theirs);
        assert!(text.contains("belongs to uid 65534"), "{text}");
        // Their link to a directory of ours.
        let mine = root.path().join("mine");
        std::fs::create_dir(&mine).expect("mkdir");
        let link = root.path().join("link");
        std::os::unix::fs::symlink(&mine, &link).expect("symlink");
        std::os::unix::fs::lchown(&link, Some(nobody), Some(nobody)).expect("lchown");
        let text = err(&link);
        assert!(text.contains("a symbolic link of uid 65534"), "{text}");
    }
}
