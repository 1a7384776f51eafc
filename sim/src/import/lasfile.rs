//! LAS / LAZ reader, through the `las` crate (LAZ by its pure-Rust `laz` feature).

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use glam::DVec3;

use super::{Collector, ImportError, PointMap, ReadStats};

/// Points decoded per batch (bounds memory whatever the header claims).
const BATCH: u64 = 1 << 16;

/// Reads a LAS or LAZ file (any point format and version the `las` crate reads); the
/// coordinates have the header's scale and offset applied. Intensity (u16) fills
/// [`PointMap::intensity`] unless it is zero for every point (LAS always has the field;
/// all-zero means the scanner did not record it).
pub fn read_las(path: &Path) -> Result<PointMap, ImportError> {
    read_las_stats(path).map(|(m, _)| m)
}

pub(crate) fn read_las_stats(path: &Path) -> Result<(PointMap, ReadStats), ImportError> {
    let file = File::open(path).map_err(|e| ImportError::io(path, e))?;
    // The LAZ decoder is third-party code: a panic on a corrupt stream is reported as a
    // Format error rather than unwinding through the caller.
    match catch_unwind(AssertUnwindSafe(|| read_inner(path, file))) {
        Ok(r) => r,
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(ImportError::format(
                path,
                format!("LAS/LAZ decoder failed on corrupt data: {msg}"),
            ))
        }
    }
}

/// Checks the lengths in the LAS header against the file's size, so that a truncated file
/// is reported as such (the `las` crate says only "failed to fill whole buffer").
/// Field offsets are those of the ASPRS LAS 1.0-1.4 public header block.
fn precheck(path: &Path, file: &mut File) -> Result<(), ImportError> {
    let len = file.metadata().map_err(|e| ImportError::io(path, e))?.len();
    let mut head = [0u8; 255];
    let n = read_up_to(file, &mut head).map_err(|e| ImportError::io(path, e))?;
    file.seek(SeekFrom::Start(0))
        .map_err(|e| ImportError::io(path, e))?;
    if &head[..n.min(4)] != b"LASF" {
        return Ok(()); // the las crate names the bad signature
    }
    let u16_at = |o: usize| u16::from_le_bytes([head[o], head[o + 1]]) as u64;
    let u32_at =
        |o: usize| u32::from_le_bytes([head[o], head[o + 1], head[o + 2], head[o + 3]]) as u64;
    if n < 227 {
        return Err(ImportError::format(
            path,
            format!("LAS header: truncated: the file has {len} bytes, a LAS header needs 227"),
        ));
    }
    let header_size = u16_at(94);
    let offset = u32_at(96);
    let format = head[104];
    let record = u16_at(105);
    let mut points = u32_at(107);
    if points == 0 && head[24] == 1 && head[25] >= 4 && header_size >= 255 && n >= 255 {
        points = u64::from_le_bytes(head[247..255].try_into().unwrap_or([0; 8]));
    }
    if offset > len {
        return Err(ImportError::format(
            path,
            format!("truncated: point data starts at byte {offset} (header) but the file has {len} bytes"),
        ));
    }
    let compressed = format & 0xc0 != 0;
    if !compressed && record > 0 {
        let have = (len - offset) / record;
        if have < points {
            return Err(ImportError::format(
                path,
                format!(
                    "truncated: {have} of {points} points ({record}-byte records from byte {offset}, file {len} bytes)"
                ),
            ));
        }
    }
    if compressed && len - offset >= 8 {
        let mut b = [0u8; 8];
        file.seek(SeekFrom::Start(offset))
            .and_then(|_| file.read_exact(&mut b))
            .and_then(|_| file.seek(SeekFrom::Start(0)))
            .map_err(|e| ImportError::io(path, e))?;
        let table = i64::from_le_bytes(b);
        // -1: no chunk table (written while streaming); otherwise it must be in the file.
        if table != -1 && (table < 0 || table as u64 >= len) {
            return Err(ImportError::format(
                path,
                format!(
                    "truncated: LAZ chunk table offset {table} (at byte {offset}) is beyond the end of the file ({len} bytes)"
                ),
            ));
        }
    }
    Ok(())
}

/// Reads into `buf` until it is full or the file ends; returns the bytes read.
fn read_up_to(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

fn read_inner(path: &Path, mut file: File) -> Result<(PointMap, ReadStats), ImportError> {
    precheck(path, &mut file)?;
    let mut reader = las::Reader::new(BufReader::new(file))
        .map_err(|e| ImportError::format(path, format!("LAS header: {e}")))?;
    let header = reader.header();
    let declared = header.number_of_points();
    let compressed = header.point_format().is_compressed;
    let mut pd = las::PointDataBuilder::new().for_header(header).build();
    let mut col = Collector::new(declared.min(BATCH * 16) as usize, true);
    let mut any_intensity = false;
    let mut done = 0u64;
    while done < declared {
        let got = reader.fill_points(BATCH, &mut pd).map_err(|e| {
            ImportError::format(
                path,
                format!(
                    "{}: point {done} of {declared}: {e}",
                    if compressed { "LAZ data" } else { "LAS data" }
                ),
            )
        })?;
        if got == 0 {
            break;
        }
        for (((x, y), z), i) in pd.x().zip(pd.y()).zip(pd.z()).zip(pd.intensity()) {
            any_intensity |= i != 0;
            col.push(DVec3::new(x, y, z), i as f32);
        }
        done += got;
    }
    if done < declared {
        return Err(ImportError::format(
            path,
            format!("truncated: {done} of {declared} points"),
        ));
    }
    if !any_intensity {
        col.intensity = Vec::new();
        col.has_intensity = false;
    }
    col.finish(path, declared)
}
