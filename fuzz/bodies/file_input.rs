//! The readers under fuzzing take paths: each input is written to a file of this process
//! in /dev/shm (memory, not disk) first.

use std::path::PathBuf;

pub fn as_file(data: &[u8], extension: &str) -> PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let path = dir.join(format!("aeos-fuzz-{}.{extension}", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        panic!("cannot write the fuzz input to {}", path.display());
    }
    path
}
