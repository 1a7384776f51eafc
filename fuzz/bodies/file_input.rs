//! The readers under fuzzing take paths: each input is written to a file of this process
//! in /dev/shm (memory, not disk) first, and removed when the body is done with it.

use std::path::{Path, PathBuf};

/// An input written out as a file; removed on drop, so that no run leaves one behind.
pub struct InputFile(PathBuf);

impl std::ops::Deref for InputFile {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for InputFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

pub fn as_file(data: &[u8], extension: &str) -> InputFile {
    let dir = if Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let path = dir.join(format!("aeos-fuzz-{}.{extension}", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        panic!("cannot write the fuzz input to {}", path.display());
    }
    InputFile(path)
}
