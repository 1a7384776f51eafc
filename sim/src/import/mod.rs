//! Readers of real point-cloud maps: PCD (ascii, binary, binary_compressed), PLY (ascii,
//! binary little/big endian) and LAS/LAZ; a voxel-grid downsampler; a binary PLY writer.
//!
//! Every reader loads the file whole (maps are well under 100 MB), checks each length read
//! from the file against the bytes that are really there before it allocates or indexes, and
//! reports a malformed file as [`ImportError::Format`] naming the file, what is wrong and
//! where (header line, field, byte offset or point index). Points with a NaN or infinite
//! coordinate (organised clouds mark "no return" with NaN) are dropped and counted in a
//! `tracing::debug!` event; a file left with no valid point is [`ImportError::Empty`].

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use glam::DVec3;

mod lasfile;
mod lzf;
mod pcd;
mod ply;
#[cfg(test)]
mod tests;

pub use lasfile::read_las;
pub use pcd::read_pcd;
pub use ply::read_ply;

/// A point cloud read from a file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointMap {
    /// Points in the file's frame, metres; only finite points are kept.
    pub points: Vec<DVec3>,
    /// Per-point intensity if the file had one (else empty); same length and order as
    /// `points` when present.
    pub intensity: Vec<f32>,
}

/// Why a map could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file is malformed; `reason` says what is wrong and where.
    #[error("{}: {reason}", path.display())]
    Format { path: PathBuf, reason: String },
    /// A well-formed file that uses something this module does not read.
    #[error("{}: unsupported: {what}", path.display())]
    Unsupported { path: PathBuf, what: String },
    /// The file is well formed but holds no point with finite coordinates.
    #[error("{}: no valid points (no point with finite x y z)", path.display())]
    Empty { path: PathBuf },
}

impl ImportError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        ImportError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn format(path: &Path, reason: impl Into<String>) -> Self {
        ImportError::Format {
            path: path.to_path_buf(),
            reason: reason.into(),
        }
    }
}

/// Reads a map, choosing the reader by the file's extension (`.pcd`, `.ply`, `.las`, `.laz`;
/// case-insensitive). Any other extension is [`ImportError::Unsupported`].
pub fn read_map(path: &Path) -> Result<PointMap, ImportError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("pcd") => read_pcd(path),
        Some("ply") => read_ply(path),
        Some("las") | Some("laz") => read_las(path),
        Some(other) => Err(ImportError::Unsupported {
            path: path.to_path_buf(),
            what: format!("extension '.{other}' (expected .pcd, .ply, .las or .laz)"),
        }),
        None => Err(ImportError::Unsupported {
            path: path.to_path_buf(),
            what: "no file extension (expected .pcd, .ply, .las or .laz)".to_string(),
        }),
    }
}

/// Keeps one point per occupied voxel of edge `voxel_m`: the centroid of that voxel's points.
/// Voxel `(i, j, k)` holds the points with `floor(p / voxel_m) == (i, j, k)`; the output is
/// sorted by voxel key (i, then j, then k), so it depends only on the input. Non-finite
/// points are ignored.
///
/// # Panics
/// If `voxel_m` is not finite and positive (a caller's mistake, never the file's).
pub fn voxel_downsample(points: &[DVec3], voxel_m: f64) -> Vec<DVec3> {
    assert!(
        voxel_m.is_finite() && voxel_m > 0.0,
        "voxel_downsample: voxel_m must be finite and > 0, got {voxel_m}"
    );
    let inv = 1.0 / voxel_m;
    // Sum and count per voxel, in input order (so the sums are reproducible).
    let mut cells: HashMap<(i64, i64, i64), (DVec3, u64)> = HashMap::new();
    for p in points.iter().filter(|p| p.is_finite()) {
        let c = (*p * inv).floor();
        // `as` saturates; only absurd coordinates (> 9e18 voxels) could collide.
        let key = (c.x as i64, c.y as i64, c.z as i64);
        let e = cells.entry(key).or_insert((DVec3::ZERO, 0));
        e.0 += *p;
        e.1 += 1;
    }
    let mut out: Vec<((i64, i64, i64), DVec3)> = cells
        .into_iter()
        .map(|(k, (sum, n))| (k, sum / n as f64))
        .collect();
    out.sort_unstable_by_key(|(k, _)| *k);
    out.into_iter().map(|(_, p)| p).collect()
}

/// Writes `points` as a binary_little_endian PLY with `float x y z` (f32) vertices, for
/// `aeos sim export`.
pub fn write_ply(path: &Path, points: &[DVec3]) -> Result<(), ImportError> {
    let file = File::create(path).map_err(|e| ImportError::io(path, e))?;
    let mut w = BufWriter::new(file);
    let write_all = |w: &mut BufWriter<File>| -> std::io::Result<()> {
        write!(
            w,
            "ply\nformat binary_little_endian 1.0\ncomment written by aeos-sim\n\
             element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
             end_header\n",
            points.len()
        )?;
        for p in points {
            let mut rec = [0u8; 12];
            rec[0..4].copy_from_slice(&(p.x as f32).to_le_bytes());
            rec[4..8].copy_from_slice(&(p.y as f32).to_le_bytes());
            rec[8..12].copy_from_slice(&(p.z as f32).to_le_bytes());
            w.write_all(&rec)?;
        }
        w.flush()
    };
    write_all(&mut w).map_err(|e| ImportError::io(path, e))
}

// ---------------------------------------------------------------------------------------
// Shared by the readers.

/// A scalar type of a PCD field or PLY property.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F16,
    F32,
    F64,
}

impl Scalar {
    pub(crate) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 | Scalar::F16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// Decodes one value from the start of `b`; `None` if `b` is too short.
    #[inline]
    pub(crate) fn decode(self, b: &[u8], big_endian: bool) -> Option<f64> {
        macro_rules! get {
            ($t:ty, $n:expr) => {{
                let a: [u8; $n] = b.get(..$n)?.try_into().ok()?;
                if big_endian {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            }};
        }
        Some(match self {
            Scalar::I8 => get!(i8, 1) as f64,
            Scalar::U8 => get!(u8, 1) as f64,
            Scalar::I16 => get!(i16, 2) as f64,
            Scalar::U16 => get!(u16, 2) as f64,
            Scalar::I32 => get!(i32, 4) as f64,
            Scalar::U32 => get!(u32, 4) as f64,
            Scalar::I64 => get!(i64, 8) as f64,
            Scalar::U64 => get!(u64, 8) as f64,
            Scalar::F16 => f16_to_f64(get!(u16, 2)),
            Scalar::F32 => get!(f32, 4) as f64,
            Scalar::F64 => get!(f64, 8),
        })
    }
}

/// Parses an ascii value of type `s`: float types at their own precision (so "0.1" of a
/// float32 field is the f32 nearest 0.1, the same value a binary file would hold), other
/// types as f64.
#[inline]
pub(crate) fn parse_ascii(s: Scalar, tok: &str) -> Option<f64> {
    match s {
        Scalar::F16 | Scalar::F32 => tok.parse::<f32>().ok().map(f64::from),
        _ => tok.parse::<f64>().ok(),
    }
}

/// IEEE 754 half precision to f64.
fn f16_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let frac = (h & 0x3ff) as f64;
    match exp {
        0 => sign * frac * 2f64.powi(-24),
        31 if frac == 0.0 => sign * f64::INFINITY,
        31 => f64::NAN,
        e => sign * (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

/// Collects points, dropping non-finite ones.
pub(crate) struct Collector {
    pub points: Vec<DVec3>,
    pub intensity: Vec<f32>,
    pub has_intensity: bool,
    pub dropped: u64,
}

/// What a reader saw besides the points (for logs and tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ReadStats {
    /// Points the file declares.
    pub declared: u64,
    /// Points dropped for a NaN or infinite coordinate.
    pub dropped: u64,
}

impl Collector {
    pub(crate) fn new(capacity: usize, has_intensity: bool) -> Self {
        Collector {
            points: Vec::with_capacity(capacity),
            intensity: Vec::with_capacity(if has_intensity { capacity } else { 0 }),
            has_intensity,
            dropped: 0,
        }
    }

    #[inline]
    pub(crate) fn push(&mut self, p: DVec3, intensity: f32) {
        if p.is_finite() {
            self.points.push(p);
            if self.has_intensity {
                self.intensity.push(intensity);
            }
        } else {
            self.dropped += 1;
        }
    }

    pub(crate) fn finish(
        self,
        path: &Path,
        declared: u64,
    ) -> Result<(PointMap, ReadStats), ImportError> {
        if self.dropped > 0 {
            tracing::debug!(
                path = %path.display(),
                dropped = self.dropped,
                declared,
                "dropped points with NaN or infinite coordinates"
            );
        }
        if self.points.is_empty() {
            return Err(ImportError::Empty {
                path: path.to_path_buf(),
            });
        }
        let stats = ReadStats {
            declared,
            dropped: self.dropped,
        };
        Ok((
            PointMap {
                points: self.points,
                intensity: self.intensity,
            },
            stats,
        ))
    }
}

/// Reads a whole file.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, ImportError> {
    std::fs::read(path).map_err(|e| ImportError::io(path, e))
}

/// Splits the next line (without `\n` / `\r\n`) off `buf` at `pos`; returns it and the
/// position after its terminator, or `None` at the end of `buf`.
pub(crate) fn next_line(buf: &[u8], pos: usize) -> Option<(&[u8], usize)> {
    let rest = buf.get(pos..)?;
    if rest.is_empty() {
        return None;
    }
    let (line, next) = match rest.iter().position(|&b| b == b'\n') {
        Some(i) => (&rest[..i], pos + i + 1),
        None => (rest, buf.len()),
    };
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    Some((line, next))
}
