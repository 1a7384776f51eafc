//! Embeds the source version for `aeos eval`'s cache: the git commit, and whether the
//! working tree had changes (then the cache keys on the binary's own digest instead).

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/index");
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_default();
    // Changes to tracked files make the commit an incomplete name for the code.
    let dirty =
        git(&["status", "--porcelain", "--untracked-files=no"]).is_none_or(|s| !s.is_empty());
    println!("cargo:rustc-env=AEOS_SOURCE_COMMIT={commit}");
    println!(
        "cargo:rustc-env=AEOS_SOURCE_DIRTY={}",
        if dirty { "1" } else { "0" }
    );
}
