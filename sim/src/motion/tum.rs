//! TUM trajectory files: one pose per line, `t x y z qx qy qz qw` (time in seconds,
//! position in metres, unit quaternion `world_from_body`), `#` comments and blank lines
//! allowed. The format of the TUM RGB-D benchmark, `evo` and the CTU UAV datasets.

use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};

use aeos_types::RigidTransform;

/// One pose of a TUM trajectory; the quaternion is normalised on reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TumSample {
    pub time_s: f64,
    pub position: DVec3,
    pub orientation: DQuat,
}

impl TumSample {
    pub fn pose(&self) -> RigidTransform {
        RigidTransform::new(self.orientation, self.position)
    }
}

/// Why a TUM file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TumError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Format {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}:{line}: time {time_s} s is not after the previous sample's {previous_s} s")]
    NonIncreasingTime {
        path: PathBuf,
        line: usize,
        time_s: f64,
        previous_s: f64,
    },
    #[error("sample {index}: {what}")]
    Write { index: usize, what: &'static str },
}

const FIELDS: [&str; 8] = ["t", "x", "y", "z", "qx", "qy", "qz", "qw"];

/// Reads a TUM trajectory. Every data line must hold exactly 8 finite numbers, a quaternion
/// of non-zero length (normalised here) and a time after the previous line's. A file with
/// no data line gives an empty vector.
pub fn read_tum(path: &Path) -> Result<Vec<TumSample>, TumError> {
    let lines = read_tum_lines(path)?;
    let mut out: Vec<TumSample> = Vec::with_capacity(lines.len());
    for (line, sample) in lines {
        if let Some(prev) = out.last() {
            if sample.time_s <= prev.time_s {
                return Err(TumError::NonIncreasingTime {
                    path: path.to_owned(),
                    line,
                    time_s: sample.time_s,
                    previous_s: prev.time_s,
                });
            }
        }
        out.push(sample);
    }
    Ok(out)
}

/// Every pose line of a TUM file with its 1-based line number, checked line by line (8
/// finite numbers, a quaternion that can be normalised) but not for time order: for tools
/// that must read files as others do (evo keeps repeated stamps).
pub fn read_tum_lines(path: &Path) -> Result<Vec<(usize, TumSample)>, TumError> {
    let text = fs::read_to_string(path).map_err(|source| TumError::Io {
        path: path.to_owned(),
        source,
    })?;
    let format = |line: usize, message: String| TumError::Format {
        path: path.to_owned(),
        line,
        message,
    };
    let mut out: Vec<(usize, TumSample)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.trim();
        if content.is_empty() || content.starts_with('#') {
            continue;
        }
        let mut v = [0.0f64; 8];
        let mut count = 0;
        for token in content.split_whitespace() {
            if count == 8 {
                return Err(format(
                    line,
                    format!("more than 8 numbers (expected t x y z qx qy qz qw): {content:?}"),
                ));
            }
            v[count] = token.parse().map_err(|_| {
                format(
                    line,
                    format!("field {} ({token:?}) is not a number", FIELDS[count]),
                )
            })?;
            if !v[count].is_finite() {
                return Err(format(
                    line,
                    format!("field {} is not finite ({token})", FIELDS[count]),
                ));
            }
            count += 1;
        }
        if count < 8 {
            return Err(format(
                line,
                format!("{count} numbers, expected 8 (t x y z qx qy qz qw)"),
            ));
        }
        let q = DQuat::from_xyzw(v[4], v[5], v[6], v[7]);
        let norm = q.length();
        if norm < 1e-6 {
            return Err(format(
                line,
                format!("quaternion has length {norm}, cannot normalise"),
            ));
        }
        out.push((
            line,
            TumSample {
                time_s: v[0],
                position: DVec3::new(v[1], v[2], v[3]),
                orientation: q / norm,
            },
        ));
    }
    Ok(out)
}

/// Writes poses `(time_s, world_from_body)` as a TUM file with a header comment. Numbers
/// are written in Rust's shortest round-trip form, so [`read_tum`] gives them back exactly.
pub fn write_tum(path: &Path, poses: &[(f64, RigidTransform)]) -> Result<(), TumError> {
    let mut text = String::from("# timestamp tx ty tz qx qy qz qw\n");
    for (index, (t, pose)) in poses.iter().enumerate() {
        if !t.is_finite() {
            return Err(TumError::Write {
                index,
                what: "time is not finite",
            });
        }
        if !pose.is_finite() {
            return Err(TumError::Write {
                index,
                what: "pose is not finite",
            });
        }
        let (p, q) = (pose.translation, pose.rotation);
        // Writing to a String cannot fail.
        let _ = writeln!(
            text,
            "{t} {} {} {} {} {} {} {}",
            p.x, p.y, p.z, q.x, q.y, q.z, q.w
        );
    }
    let io = |source| TumError::Io {
        path: path.to_owned(),
        source,
    };
    let mut file = fs::File::create(path).map_err(io)?;
    file.write_all(text.as_bytes()).map_err(io)?;
    file.sync_all().map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path in a directory of its own, removed when the returned guard drops.
    fn temp_path(name: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        (dir, path)
    }

    #[test]
    fn write_then_read_round_trips_exactly() {
        let (_dir, path) = temp_path("round_trip.txt");
        let poses: Vec<(f64, RigidTransform)> = (0..20)
            .map(|i| {
                let t = 1_595_444_159.265_51 + 0.1 * i as f64;
                let q = DQuat::from_euler(glam::EulerRot::ZYX, 0.3 * i as f64, 0.05, -0.02);
                (
                    t,
                    RigidTransform::new(q, DVec3::new(i as f64 / 3.0, -1.5, 1e-3 * i as f64)),
                )
            })
            .collect();
        write_tum(&path, &poses).unwrap();
        let back = read_tum(&path).unwrap();
        assert_eq!(back.len(), poses.len());
        for (s, (t, p)) in back.iter().zip(&poses) {
            assert_eq!(s.time_s, *t);
            assert_eq!(s.position, p.translation);
            // Normalising an already unit quaternion may move the last bit.
            assert!(s.orientation.angle_between(p.rotation) < 1e-12);
        }
    }

    #[test]
    fn bad_lines_are_reported_with_file_and_line() {
        let cases = [
            ("# header\n0 0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n", 3, "7 numbers"),
            ("0 0 0 0 0 0 0 1 9\n", 1, "more than 8"),
            ("\n\n0 0 0 abc 0 0 0 1\n", 3, "field z"),
            ("0 0 0 0 0 0 0 1\n1 NaN 0 0 0 0 0 1\n", 2, "not finite"),
            ("0 0 0 0 0 0 0 0\n", 1, "quaternion"),
            (
                "0 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n",
                3,
                "not after",
            ),
        ];
        for (k, (text, line, needle)) in cases.iter().enumerate() {
            let (_dir, path) = temp_path(&format!("bad{k}.txt"));
            fs::write(&path, text).unwrap();
            let err = read_tum(&path).unwrap_err().to_string();
            let location = format!("bad{k}.txt:{line}:");
            assert!(err.contains(&location), "{err:?} lacks {location:?}");
            assert!(err.contains(needle), "{err:?} lacks {needle:?}");
        }
        let missing = read_tum(Path::new("/nonexistent/aeos.txt")).unwrap_err();
        assert!(missing.to_string().contains("/nonexistent/aeos.txt"));
    }

    #[test]
    fn comments_blank_lines_and_unnormalised_quaternions() {
        let (_dir, path) = temp_path("comments.txt");
        fs::write(
            &path,
            "# t x y z qx qy qz qw\n\n  \n1.5 1 2 3 0 0 0 2\n# mid\n2.5 1 2 3 0 0 0.6 0.8\n",
        )
        .unwrap();
        let s = read_tum(&path).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].orientation, DQuat::IDENTITY);
        assert_eq!(s[1].time_s, 2.5);
        assert!((s[1].orientation.length() - 1.0).abs() < 1e-15);
    }
}
