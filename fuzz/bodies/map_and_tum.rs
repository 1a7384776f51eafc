//! The map readers of `aeos sim record --map` (PCD, PLY, LAS/LAZ) and the TUM reader of
//! `aeos ape` and the evaluation, on arbitrary bytes: the first byte picks the reader.

use super::file_input;

pub fn run(data: &[u8]) {
    let Some((&which, body)) = data.split_first() else {
        return;
    };
    match which % 4 {
        0 => {
            let _ = aeos_sim::import::read_pcd(&file_input::as_file(body, "pcd"));
        }
        1 => {
            let _ = aeos_sim::import::read_ply(&file_input::as_file(body, "ply"));
        }
        2 => {
            let _ = aeos_sim::import::read_las(&file_input::as_file(body, "las"));
        }
        _ => {
            let path = file_input::as_file(body, "tum");
            let _ = aeos_sim::motion::read_tum(&path);
            let _ = aeos_sim::motion::read_tum_lines(&path);
        }
    }
}
