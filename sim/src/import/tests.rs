//! Tests of the map readers: the real maps in shared/data (skipped when absent), round trips
//! through files written here, malformed files, and the voxel downsampler.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::DVec3;

use super::lasfile::read_las_stats;
use super::pcd::read_pcd_stats;
use super::ply::read_ply_stats;
use super::*;

// ---------------------------------------------------------------------------------------
// Helpers

fn maps_dir() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/maps");
    dir.is_dir().then_some(dir)
}

fn map_file(name: &str) -> Option<PathBuf> {
    let Some(dir) = maps_dir() else {
        eprintln!("SKIPPED: shared/data/maps not found next to the workspace; no test of {name}");
        return None;
    };
    let p = dir.join(name);
    if !p.is_file() {
        eprintln!("SKIPPED: {} not found", p.display());
        return None;
    }
    Some(p)
}

fn bbox(points: &[DVec3]) -> (DVec3, DVec3) {
    points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    )
}

fn assert_extent_near(name: &str, ext: DVec3, want: DVec3, tol: f64) {
    for k in 0..3 {
        let rel = (ext[k] - want[k]).abs() / want[k];
        assert!(
            rel <= tol,
            "{name}: extent[{k}] = {:.2} m, expected {:.2} m within {:.0}%",
            ext[k],
            want[k],
            tol * 100.0
        );
    }
}

fn report(name: &str, m: &PointMap, s: &ReadStats) -> DVec3 {
    let (lo, hi) = bbox(&m.points);
    let ext = hi - lo;
    eprintln!(
        "{name}: {} points kept of {} declared ({} non-finite dropped), intensity {}, \
         extent {:.2} x {:.2} x {:.2} m, min ({:.2}, {:.2}, {:.2}), max ({:.2}, {:.2}, {:.2})",
        m.points.len(),
        s.declared,
        s.dropped,
        if m.intensity.is_empty() {
            "none"
        } else {
            "yes"
        },
        ext.x,
        ext.y,
        ext.z,
        lo.x,
        lo.y,
        lo.z,
        hi.x,
        hi.y,
        hi.z
    );
    assert!(m.points.iter().all(|p| p.is_finite()));
    assert!(m.intensity.is_empty() || m.intensity.len() == m.points.len());
    ext
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn format_err(r: Result<PointMap, ImportError>) -> String {
    match r {
        Err(e @ ImportError::Format { .. }) => e.to_string(),
        Err(e) => panic!("expected a Format error, got {e:?}"),
        Ok(m) => panic!("expected a Format error, got {} points", m.points.len()),
    }
}

fn assert_msg(msg: &str, file: &str, needles: &[&str]) {
    assert!(msg.contains(file), "message does not name {file}: {msg}");
    for n in needles {
        assert!(msg.contains(n), "message lacks '{n}': {msg}");
    }
    eprintln!("ok: {msg}");
}

/// A greedy LZF compressor (hash of 3 bytes, offsets up to 8192, lengths up to 264).
fn lzf_compress(input: &[u8]) -> Vec<u8> {
    fn flush(out: &mut Vec<u8>, lit: &mut Vec<u8>) {
        for chunk in lit.chunks(32) {
            out.push((chunk.len() - 1) as u8);
            out.extend_from_slice(chunk);
        }
        lit.clear();
    }
    let mut out = Vec::new();
    let mut lit = Vec::new();
    let mut table: HashMap<[u8; 3], usize> = HashMap::new();
    let mut i = 0;
    while i < input.len() {
        if i + 3 <= input.len() {
            let key = [input[i], input[i + 1], input[i + 2]];
            if let Some(&j) = table.get(&key) {
                let off = i - j;
                if (1..=8192).contains(&off) {
                    let mut len = 3;
                    while i + len < input.len() && len < 264 && input[j + len] == input[i + len] {
                        len += 1;
                    }
                    flush(&mut out, &mut lit);
                    let (l, o) = (len - 2, off - 1);
                    if l < 7 {
                        out.push(((l << 5) | (o >> 8)) as u8);
                    } else {
                        out.push(((7 << 5) | (o >> 8)) as u8);
                        out.push((l - 7) as u8);
                    }
                    out.push((o & 0xff) as u8);
                    for k in i..i + len {
                        if k + 3 <= input.len() {
                            table.insert([input[k], input[k + 1], input[k + 2]], k);
                        }
                    }
                    i += len;
                    continue;
                }
            }
            table.insert(key, i);
        }
        lit.push(input[i]);
        i += 1;
    }
    flush(&mut out, &mut lit);
    out
}

/// LZF made only of literal runs (valid LZF, no compression).
fn lzf_literal_only(input: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    for chunk in input.chunks(32) {
        out.push((chunk.len() - 1) as u8);
        out.extend_from_slice(chunk);
    }
    out
}

/// Test points with f32-exact coordinates, some repeated (so LZF finds matches), one NaN.
struct Sample {
    xyz: Vec<[f32; 3]>,
    intensity: Vec<f32>,
}

fn sample() -> Sample {
    let mut xyz = Vec::new();
    let mut intensity = Vec::new();
    for i in 0..300 {
        let t = i as f32 * 0.37;
        xyz.push([
            t.sin() * 4.0 + 0.1,
            t.cos() * 3.0 - 7.25,
            (i % 7) as f32 * 0.5,
        ]);
        intensity.push((i % 50) as f32 * 1.5);
    }
    xyz[17] = [f32::NAN, f32::NAN, f32::NAN]; // an organised cloud's "no return"
    xyz[42][2] = f32::INFINITY;
    Sample { xyz, intensity }
}

/// The map a reader should return for `sample()`.
fn expected(s: &Sample) -> PointMap {
    let mut m = PointMap::default();
    for (p, i) in s.xyz.iter().zip(&s.intensity) {
        let p = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        if p.is_finite() {
            m.points.push(p);
            m.intensity.push(*i);
        }
    }
    m
}

// PCD of the sample: x y z F4, intensity F4, ring U2, t F8 x2, label I1.
const PCD_FIELDS: &str = "FIELDS x y z intensity ring t label\nSIZE 4 4 4 4 2 8 1\n\
                          TYPE F F F F U F I\nCOUNT 1 1 1 1 1 2 1\n";

fn pcd_header(n: usize, data: &str) -> String {
    format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n{PCD_FIELDS}\
         WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    )
}

fn pcd_ascii(s: &Sample) -> Vec<u8> {
    let mut out = pcd_header(s.xyz.len(), "ascii");
    for (i, (p, it)) in s.xyz.iter().zip(&s.intensity).enumerate() {
        let f = |v: f32| {
            if v.is_nan() {
                "nan".to_string()
            } else {
                format!("{v}")
            }
        };
        out += &format!(
            "{} {} {} {} {} {} {} {}\n",
            f(p[0]),
            f(p[1]),
            f(p[2]),
            it,
            i % 64,
            i as f64 * 0.001,
            -1.5,
            -(i as i32 % 100)
        );
    }
    out.into_bytes()
}

/// One point's record, point-major.
fn pcd_record(s: &Sample, i: usize) -> Vec<u8> {
    let p = s.xyz[i];
    let mut r = Vec::new();
    for v in p {
        r.extend_from_slice(&v.to_le_bytes());
    }
    r.extend_from_slice(&s.intensity[i].to_le_bytes());
    r.extend_from_slice(&((i % 64) as u16).to_le_bytes());
    r.extend_from_slice(&(i as f64 * 0.001).to_le_bytes());
    r.extend_from_slice(&(-1.5f64).to_le_bytes());
    r.push((-(i as i32 % 100)) as i8 as u8);
    r
}

fn pcd_binary(s: &Sample) -> Vec<u8> {
    let mut out = pcd_header(s.xyz.len(), "binary").into_bytes();
    for i in 0..s.xyz.len() {
        out.extend(pcd_record(s, i));
    }
    out
}

/// The records transposed to field-major (all x, then all y, ...).
fn pcd_field_major(s: &Sample) -> Vec<u8> {
    let sizes = [4usize, 4, 4, 4, 2, 16, 1];
    let recs: Vec<Vec<u8>> = (0..s.xyz.len()).map(|i| pcd_record(s, i)).collect();
    let mut raw = Vec::new();
    let mut off = 0;
    for sz in sizes {
        for r in &recs {
            raw.extend_from_slice(&r[off..off + sz]);
        }
        off += sz;
    }
    raw
}

/// binary_compressed: field-major records, then LZF.
fn pcd_compressed(s: &Sample, compress: fn(&[u8]) -> Vec<u8>) -> Vec<u8> {
    let n = s.xyz.len();
    let raw = pcd_field_major(s);
    let comp = compress(&raw);
    let mut out = pcd_header(n, "binary_compressed").into_bytes();
    out.extend_from_slice(&(comp.len() as u32).to_le_bytes());
    out.extend_from_slice(&(raw.len() as u32).to_le_bytes());
    out.extend(comp);
    out
}

// ---------------------------------------------------------------------------------------
// Real data

#[test]
fn import_real_room_scan1_pcd() {
    let Some(p) = map_file("room_scan1.pcd") else {
        return;
    };
    // POINTS as the header states it, read here independently of the reader.
    let bytes = std::fs::read(&p).unwrap();
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(1024)]).to_string();
    assert!(head.contains("DATA binary_compressed"));
    let points: u64 = head
        .lines()
        .find_map(|l| l.strip_prefix("POINTS "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let (m, s) = read_pcd_stats(&p).unwrap();
    let ext = report("room_scan1.pcd", &m, &s);
    assert_eq!(s.declared, points);
    assert_eq!(m.points.len() as u64, points - s.dropped);
    assert_eq!(m.points.len(), 112_586);
    // The scan sees through a doorway: the full box is 29 x 14.5 x 3 m (checked against an
    // independent decoder), the bulk of the points a room of about 7 x 7 x 3 m.
    let (lo, hi) = bbox(&m.points);
    let want_lo = DVec3::new(-13.7998, -6.4928, -1.3517);
    let want_hi = DVec3::new(15.4471, 7.9796, 1.7091);
    assert!((lo - want_lo).abs().max_element() < 1e-3, "min {lo}");
    assert!((hi - want_hi).abs().max_element() < 1e-3, "max {hi}");
    assert!(ext.max_element() < 40.0);
    let n = m.points.len();
    for k in 0..3 {
        let mut v: Vec<f64> = m.points.iter().map(|p| p[k]).collect();
        v.sort_by(f64::total_cmp);
        let robust = v[n * 99 / 100] - v[n / 100];
        eprintln!("room_scan1.pcd: 1st-99th percentile extent[{k}] = {robust:.2} m");
        assert!(
            (2.0..12.0).contains(&robust),
            "room extent[{k}] = {robust} m (1st-99th percentile) is not room-sized"
        );
    }
    // read_map dispatches the same.
    assert_eq!(read_map(&p).unwrap(), m);
}

#[test]
fn import_real_ouster_map_ply() {
    let Some(p) = map_file("ouster_map.ply") else {
        return;
    };
    let (m, s) = read_ply_stats(&p).unwrap();
    let ext = report("ouster_map.ply", &m, &s);
    assert_eq!(s.declared, 155_000);
    assert_eq!(m.points.len() as u64, 155_000 - s.dropped);
    assert!(m.points.len() > 150_000);
    assert_extent_near("ouster_map.ply", ext, DVec3::new(492.0, 127.0, 22.0), 0.05);
}

#[test]
fn import_real_pine_plot_laz() {
    let Some(p) = map_file("pine_plot.laz") else {
        return;
    };
    let (m, s) = read_las_stats(&p).unwrap();
    let ext = report("pine_plot.laz", &m, &s);
    assert_eq!(m.points.len() as u64, s.declared - s.dropped);
    assert!(
        (m.points.len() as f64 - 114_000.0).abs() < 0.02 * 114_000.0,
        "{}",
        m.points.len()
    );
    assert_extent_near("pine_plot.laz", ext, DVec3::new(10.0, 10.0, 20.0), 0.1);
}

#[test]
fn import_real_mixed_conifer_laz() {
    let Some(p) = map_file("MixedConifer.laz") else {
        return;
    };
    let (m, s) = read_las_stats(&p).unwrap();
    let ext = report("MixedConifer.laz", &m, &s);
    assert_eq!(m.points.len() as u64, s.declared - s.dropped);
    assert!(
        (m.points.len() as f64 - 37_700.0).abs() < 0.02 * 37_700.0,
        "{}",
        m.points.len()
    );
    assert_extent_near("MixedConifer.laz", ext, DVec3::new(90.0, 90.0, 32.0), 0.1);
}

#[test]
fn import_real_las_corrupted_copies_are_format_errors() {
    let Some(p) = map_file("pine_plot.laz") else {
        return;
    };
    let bytes = std::fs::read(&p).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // Header cut short.
    let f = write(dir.path(), "cut_header.laz", &bytes[..150]);
    let msg = format_err(read_las(&f));
    assert_msg(&msg, "cut_header.laz", &["LAS header", "truncated"]);
    // Point data cut in half.
    let f = write(dir.path(), "cut_half.laz", &bytes[..bytes.len() / 2]);
    let msg = format_err(read_map(&f));
    assert_msg(&msg, "cut_half.laz", &["truncated", "chunk table"]);
    // Point data overwritten with garbage: an error or (LAZ has no checksum) wrong points,
    // but never a panic.
    let mut bad = bytes.clone();
    let start = bad.len() / 3;
    for (k, b) in bad[start..start + 4096].iter_mut().enumerate() {
        *b = (k as u8).wrapping_mul(151).wrapping_add(7);
    }
    let f = write(dir.path(), "garbled.laz", &bad);
    match read_las(&f) {
        Ok(m) => eprintln!(
            "garbled.laz: decoded {} points (no checksum in LAZ)",
            m.points.len()
        ),
        Err(e) => eprintln!("garbled.laz: {e}"),
    }
}

// ---------------------------------------------------------------------------------------
// Round trips

#[test]
fn import_pcd_round_trip_ascii_binary_compressed() {
    let s = sample();
    let want = expected(&s);
    let dir = tempfile::tempdir().unwrap();
    let files = [
        write(dir.path(), "a.pcd", &pcd_ascii(&s)),
        write(dir.path(), "b.pcd", &pcd_binary(&s)),
        write(dir.path(), "c.PCD", &pcd_compressed(&s, lzf_compress)),
        write(dir.path(), "d.pcd", &pcd_compressed(&s, lzf_literal_only)),
    ];
    for f in &files {
        let (m, st) = read_pcd_stats(f).unwrap();
        assert_eq!(
            st,
            ReadStats {
                declared: 300,
                dropped: 2
            },
            "{}",
            f.display()
        );
        assert_eq!(m, want, "{}", f.display());
        assert_eq!(read_map(f).unwrap(), want, "{}", f.display());
    }
    // The compressor really used back-references.
    let c = std::fs::metadata(&files[2]).unwrap().len();
    let d = std::fs::metadata(&files[3]).unwrap().len();
    assert!(c < d * 9 / 10, "compressed {c} vs literal {d}");
}

#[test]
fn import_pcd_organised_cloud_drops_nan_and_reads_integer_xyz() {
    // Organised 3 x 2 cloud (no POINTS line), fields out of order: y I2, x U4, z F8.
    let mut out = b"VERSION .7\nFIELDS y x z\nSIZE 2 4 8\nTYPE I U F\nWIDTH 3\nHEIGHT 2\n\
                    DATA binary\n"
        .to_vec();
    for i in 0..6u32 {
        out.extend_from_slice(&(-(i as i16)).to_le_bytes());
        out.extend_from_slice(&(i * 10).to_le_bytes());
        let z = if i == 4 { f64::NAN } else { i as f64 * 0.5 };
        out.extend_from_slice(&z.to_le_bytes());
    }
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "org.pcd", &out);
    let (m, st) = read_pcd_stats(&f).unwrap();
    assert_eq!(
        st,
        ReadStats {
            declared: 6,
            dropped: 1
        }
    );
    assert!(m.intensity.is_empty());
    assert_eq!(m.points[1], DVec3::new(10.0, -1.0, 0.5));
    assert_eq!(m.points[4], DVec3::new(50.0, -5.0, 2.5));
    // All NaN -> Empty.
    let mut all_nan = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 2\nDATA ascii\n".to_vec();
    all_nan.extend_from_slice(b"nan nan nan\nnan 1 2\n");
    let f = write(dir.path(), "nan.pcd", &all_nan);
    assert!(matches!(read_pcd(&f), Err(ImportError::Empty { .. })));
}

#[test]
fn import_write_ply_round_trip() {
    let pts: Vec<DVec3> = (0..1000)
        .map(|i| {
            let t = i as f64 * 0.013;
            DVec3::new(t.sin() * 123.456789, t.cos() * -7.0, t * 1.000_000_1)
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("out.ply");
    write_ply(&f, &pts).unwrap();
    let m = read_map(&f).unwrap();
    assert!(m.intensity.is_empty());
    assert_eq!(m.points.len(), pts.len());
    for (a, b) in m.points.iter().zip(&pts) {
        let want = DVec3::new(b.x as f32 as f64, b.y as f32 as f64, b.z as f32 as f64);
        assert_eq!(*a, want);
    }
    // The header is what `aeos sim export` promises.
    let bytes = std::fs::read(&f).unwrap();
    let text = String::from_utf8_lossy(&bytes[..200]);
    assert!(text.starts_with("ply\nformat binary_little_endian 1.0\n"));
    assert_eq!(
        bytes.len(),
        text.find("end_header\n").unwrap() + 11 + 12 * pts.len()
    );
    // Unwritable path -> Io.
    let bad = dir.path().join("no/such/dir/x.ply");
    assert!(matches!(write_ply(&bad, &pts), Err(ImportError::Io { .. })));
}

#[test]
fn import_ply_ascii_with_intensity_and_faces() {
    let s = sample();
    let want = expected(&s);
    let mut t = format!(
        "ply\r\nformat ascii 1.0\r\ncomment made in a test\r\nelement vertex {}\r\n\
         property float x\r\nproperty float y\r\nproperty float32 z\r\nproperty uchar red\r\n\
         property float scalar_Intensity\r\nelement face 2\r\nproperty list uchar int vertex_indices\r\n\
         end_header\r\n",
        s.xyz.len()
    );
    for (p, i) in s.xyz.iter().zip(&s.intensity) {
        t += &format!("{} {} {} 200 {}\r\n", p[0], p[1], p[2], i);
    }
    t += "3 0 1 2\r\n3 2 3 4\r\n";
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "a.ply", t.as_bytes());
    let (m, st) = read_ply_stats(&f).unwrap();
    assert_eq!(
        st,
        ReadStats {
            declared: 300,
            dropped: 2
        }
    );
    assert_eq!(m, want);
}

fn ply_be(s: &Sample, count: usize, upto: usize) -> Vec<u8> {
    // A preceding element with a list (skipped), then vertices with a list in the middle
    // (the walk-each-vertex path), double x y z, float reflectance.
    let mut out = format!(
        "ply\nformat binary_big_endian 1.0\nelement camera 1\nproperty list uint8 float32 k\n\
         property int16 id\nelement vertex {count}\nproperty double x\nproperty double y\n\
         property list uchar ushort nbrs\nproperty double z\nproperty float reflectance\n\
         property uint t\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
    )
    .into_bytes();
    out.push(2);
    out.extend_from_slice(&1.0f32.to_be_bytes());
    out.extend_from_slice(&2.0f32.to_be_bytes());
    out.extend_from_slice(&7i16.to_be_bytes());
    for (i, (p, it)) in s.xyz.iter().zip(&s.intensity).enumerate().take(upto) {
        out.extend_from_slice(&(p[0] as f64).to_be_bytes());
        out.extend_from_slice(&(p[1] as f64).to_be_bytes());
        let k = (i % 3) as u8;
        out.push(k);
        for j in 0..k {
            out.extend_from_slice(&(j as u16 + 1).to_be_bytes());
        }
        out.extend_from_slice(&(p[2] as f64).to_be_bytes());
        out.extend_from_slice(&it.to_be_bytes());
        out.extend_from_slice(&(i as u32).to_be_bytes());
    }
    out.extend_from_slice(&[3, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2]);
    out
}

#[test]
fn import_ply_big_endian_binary() {
    let s = sample();
    let want = expected(&s);
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "be.ply", &ply_be(&s, 300, 300));
    let (m, st) = read_ply_stats(&f).unwrap();
    assert_eq!(
        st,
        ReadStats {
            declared: 300,
            dropped: 2
        }
    );
    assert_eq!(m, want);
    // Fixed-size big-endian vertices (the one-check path), int16 coordinates.
    let mut out = b"ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty int16 z\n\
                    property int8 y\nproperty uint16 x\nend_header\n"
        .to_vec();
    out.extend_from_slice(&[0xff, 0xfe, 0x05, 0x01, 0x00, 0x00, 0x10, 0x80, 0x00, 0xff]);
    let f = write(dir.path(), "be2.PLY", &out);
    let m = read_map(&f).unwrap();
    assert_eq!(
        m.points,
        vec![
            DVec3::new(256.0, 5.0, -2.0),
            DVec3::new(255.0, -128.0, 16.0)
        ]
    );
}

#[test]
fn import_las_and_laz_written_here() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["w.las", "w.laz"] {
        let f = dir.path().join(name);
        let mut b = las::Builder::from((1, 2));
        b.transforms = las::Vector {
            x: las::Transform {
                scale: 0.001,
                offset: 1000.0,
            },
            y: las::Transform {
                scale: 0.001,
                offset: -50.0,
            },
            z: las::Transform {
                scale: 0.01,
                offset: 0.0,
            },
        };
        let header = b.into_header().unwrap();
        let mut w = las::Writer::from_path(&f, header).unwrap();
        for i in 0..200 {
            w.write_point(las::Point {
                x: 1000.0 + i as f64 * 0.125,
                y: -50.0 - i as f64 * 0.5,
                z: (i % 10) as f64 * 0.25,
                intensity: i as u16 * 3,
                ..Default::default()
            })
            .unwrap();
        }
        w.close().unwrap();
        drop(w);
        let (m, st) = read_las_stats(&f).unwrap();
        assert_eq!(
            st,
            ReadStats {
                declared: 200,
                dropped: 0
            },
            "{name}"
        );
        assert_eq!(m.points.len(), 200);
        for (i, p) in m.points.iter().enumerate() {
            let want = DVec3::new(
                1000.0 + i as f64 * 0.125,
                -50.0 - i as f64 * 0.5,
                (i % 10) as f64 * 0.25,
            );
            assert!(
                (*p - want).abs().max_element() < 1e-9,
                "{name} {i}: {p} vs {want}"
            );
            assert_eq!(m.intensity[i], (i * 3) as f32);
        }
        assert_eq!(read_map(&f).unwrap(), m);
        // Cut copies: header, then point data.
        let bytes = std::fs::read(&f).unwrap();
        let cut = write(dir.path(), &format!("cut_{name}"), &bytes[..200]);
        assert_msg(
            &format_err(read_las(&cut)),
            &format!("cut_{name}"),
            &["LAS header", "truncated"],
        );
        if name.ends_with(".las") {
            let cut = write(
                dir.path(),
                "cut_pts.las",
                &bytes[..bytes.len() - 20 * 20 - 3],
            );
            assert_msg(
                &format_err(read_las(&cut)),
                "cut_pts.las",
                &["truncated: 179 of 200 points"],
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Malformed input

#[test]
fn import_pcd_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    let f = write(
        d,
        "nofields.pcd",
        b"VERSION 0.7\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA ascii\n1 2 3\n",
    );
    assert_msg(
        &format_err(read_pcd(&f)),
        "nofields.pcd",
        &["FIELDS", "line 5"],
    );

    let f = write(
        d,
        "room.pcd",
        b"# c\nVERSION 0.7\nFIELDS x y z i\nSIZE 4 4 4\nTYPE F F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2 3 4\n",
    );
    assert_msg(
        &format_err(read_pcd(&f)),
        "room.pcd",
        &["header line 4 (SIZE): 3 sizes for 4 fields"],
    );

    let f = write(
        d,
        "types.pcd",
        b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F\nPOINTS 1\nDATA ascii\n1 2 3\n",
    );
    assert_msg(
        &format_err(read_pcd(&f)),
        "types.pcd",
        &["header line 3 (TYPE): 2 types for 3 fields"],
    );

    let f = write(
        d,
        "noz.pcd",
        b"FIELDS x y q\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA ascii\n1 2 3\n",
    );
    assert_msg(&format_err(read_pcd(&f)), "noz.pcd", &["no field 'z'"]);

    let f = write(
        d,
        "f3.pcd",
        b"FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nPOINTS 1\nDATA ascii\n1 2 3\n",
    );
    assert_msg(&format_err(read_pcd(&f)), "f3.pcd", &["TYPE F with SIZE 3"]);

    // Truncated binary: POINTS 10, data for 5.
    let s = sample();
    let mut b = pcd_header(10, "binary").into_bytes();
    for i in 0..5 {
        b.extend(pcd_record(&s, i));
    }
    b.extend_from_slice(&[1, 2, 3]);
    let f = write(d, "trunc.pcd", &b);
    assert_msg(
        &format_err(read_pcd(&f)),
        "trunc.pcd",
        &["truncated", "5 of 10 points"],
    );

    // Truncated ascii: the last line removed.
    let mut a = pcd_ascii(&s);
    a.pop();
    let last = a.iter().rposition(|&c| c == b'\n').unwrap();
    a.truncate(last + 1);
    let f = write(d, "trunc_ascii.pcd", &a);
    assert_msg(
        &format_err(read_pcd(&f)),
        "trunc_ascii.pcd",
        &["truncated", "299 of 300 points"],
    );

    // Corrupt LZF: a back-reference 3 bytes back before anything was decoded.
    let n = 4usize;
    let raw_len = n * 12;
    let mut c = format!("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA binary_compressed\n")
        .into_bytes();
    let header_len = c.len();
    let lzf = [0x22u8, 0x02, 0x00, 0x00];
    c.extend_from_slice(&(lzf.len() as u32).to_le_bytes());
    c.extend_from_slice(&(raw_len as u32).to_le_bytes());
    c.extend_from_slice(&lzf);
    let f = write(d, "badlzf.pcd", &c);
    let msg = format_err(read_pcd(&f));
    assert_msg(
        &msg,
        "badlzf.pcd",
        &[
            "binary_compressed",
            "back-reference",
            &format!("byte {}", header_len + 8),
        ],
    );

    // LZF that stops short of the uncompressed size (valid runs, 100 bytes missing).
    let raw = pcd_field_major(&s);
    let lzf = lzf_literal_only(&raw[..raw.len() - 100]);
    let mut c = pcd_header(s.xyz.len(), "binary_compressed").into_bytes();
    c.extend_from_slice(&(lzf.len() as u32).to_le_bytes());
    c.extend_from_slice(&(raw.len() as u32).to_le_bytes());
    c.extend(lzf);
    let f = write(d, "short.pcd", &c);
    assert_msg(
        &format_err(read_pcd(&f)),
        "short.pcd",
        &[
            "binary_compressed",
            &format!(
                "ends after {} decompressed bytes, expected {}",
                raw.len() - 100,
                raw.len()
            ),
        ],
    );

    // Compressed size larger than the file.
    let mut c = pcd_compressed(&s, lzf_compress);
    c.truncate(c.len() - 10);
    let f = write(d, "cut.pcd", &c);
    assert_msg(
        &format_err(read_pcd(&f)),
        "cut.pcd",
        &["truncated", "compressed size"],
    );

    let f = write(
        d,
        "data.pcd",
        b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA binary_lz4\n",
    );
    assert_msg(
        &format_err(read_pcd(&f)),
        "data.pcd",
        &["(DATA)", "unknown data type 'binary_lz4'"],
    );

    let f = write(
        d,
        "nodata.pcd",
        b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\n",
    );
    assert_msg(
        &format_err(read_pcd(&f)),
        "nodata.pcd",
        &["without a DATA line"],
    );

    let f = write(
        d,
        "wh.pcd",
        b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 3\nDATA ascii\n",
    );
    assert_msg(
        &format_err(read_pcd(&f)),
        "wh.pcd",
        &["(POINTS)", "WIDTH x HEIGHT = 4"],
    );

    let f = write(
        d,
        "word.pcd",
        b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA ascii\n1 two 3\n",
    );
    assert_msg(
        &format_err(read_pcd(&f)),
        "word.pcd",
        &["line 6 (point 0), field 'y'", "'two'"],
    );

    // Missing file -> Io.
    assert!(matches!(
        read_pcd(&d.join("absent.pcd")),
        Err(ImportError::Io { .. })
    ));
}

#[test]
fn import_ply_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    let f = write(
        d,
        "noend.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n",
    );
    assert_msg(&format_err(read_ply(&f)), "noend.ply", &["end_header"]);
    // Missing end_header with binary after the header.
    let mut b =
        b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n".to_vec();
    b.extend_from_slice(&[0x9f, 0x00, 0x41, 0x42, 0x0a, 0x00]);
    let f = write(d, "noend2.ply", &b);
    assert_msg(
        &format_err(read_ply(&f)),
        "noend2.ply",
        &["header line 5", "end_header"],
    );

    let f = write(
        d,
        "noz.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n",
    );
    assert_msg(
        &format_err(read_ply(&f)),
        "noz.ply",
        &["no property 'z'", "header line 3"],
    );

    let s = sample();
    let mut out = b"ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\n\
                    property float y\nproperty float z\nend_header\n"
        .to_vec();
    for p in &s.xyz[..2] {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out.extend_from_slice(&[0, 0, 0, 0, 0]);
    let f = write(d, "map.ply", &out);
    assert_msg(
        &format_err(read_ply(&f)),
        "map.ply",
        &["truncated: 2 of 5 vertices"],
    );

    // Truncated in the list-walking path.
    let f = write(d, "be_cut.ply", &ply_be(&s, 300, 120)[..]);
    assert_msg(
        &format_err(read_ply(&f)),
        "be_cut.ply",
        &["truncated", "of 300 vertices"],
    );

    let f = write(d, "ascii_cut.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5 6\n");
    assert_msg(
        &format_err(read_ply(&f)),
        "ascii_cut.ply",
        &["truncated: 2 of 3 vertices"],
    );

    let f = write(
        d,
        "type.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n",
    );
    assert_msg(
        &format_err(read_ply(&f)),
        "type.ply",
        &["header line 4", "unknown type 'float128'"],
    );

    let f = write(d, "notply.ply", b"PLX\nformat ascii 1.0\nend_header\n");
    assert_msg(&format_err(read_ply(&f)), "notply.ply", &["first line"]);

    let f = write(
        d,
        "novertex.ply",
        b"ply\nformat ascii 1.0\nelement face 0\nend_header\n",
    );
    assert_msg(
        &format_err(read_ply(&f)),
        "novertex.ply",
        &["element vertex"],
    );
}

#[test]
fn import_las_garbage_and_unknown_extension() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(
        dir.path(),
        "garbage.las",
        b"this is not a LAS file, only some text pretending to be one",
    );
    assert_msg(&format_err(read_map(&f)), "garbage.las", &["LAS header"]);
    let f = write(dir.path(), "garbage.LAZ", &[0u8; 10]);
    assert_msg(&format_err(read_map(&f)), "garbage.LAZ", &["LAS header"]);

    let f = write(dir.path(), "cloud.xyz", b"1 2 3\n");
    match read_map(&f) {
        Err(e @ ImportError::Unsupported { .. }) => {
            let m = e.to_string();
            assert!(m.contains("cloud.xyz") && m.contains(".xyz"), "{m}");
        }
        other => panic!("expected Unsupported, got {other:?}"),
    }
    assert!(matches!(
        read_map(Path::new("noext")),
        Err(ImportError::Unsupported { .. })
    ));
}

// ---------------------------------------------------------------------------------------
// Voxel downsampling

#[test]
fn import_voxel_downsample_three_voxels() {
    let pts = vec![
        DVec3::new(0.25, 0.25, 0.25),
        DVec3::new(2.5, 0.5, 0.5),
        DVec3::new(-0.5, 0.5, 0.5),
        DVec3::new(0.75, 0.75, 0.75),
        DVec3::new(-0.25, 0.25, 0.75),
        DVec3::new(f64::NAN, 0.0, 0.0),
        DVec3::new(-0.75, 0.75, 0.25),
    ];
    let want = vec![
        DVec3::new(-0.5, 0.5, 0.5), // voxel (-1, 0, 0)
        DVec3::new(0.5, 0.5, 0.5),  // voxel (0, 0, 0)
        DVec3::new(2.5, 0.5, 0.5),  // voxel (2, 0, 0)
    ];
    assert_eq!(voxel_downsample(&pts, 1.0), want);
    // Same output whatever the input order.
    let mut rev = pts.clone();
    rev.reverse();
    assert_eq!(voxel_downsample(&rev, 1.0), want);
    let mut rot = pts.clone();
    rot.rotate_left(3);
    assert_eq!(voxel_downsample(&rot, 1.0), want);
    // A big voxel holds them all.
    assert_eq!(voxel_downsample(&pts, 8.0).len(), 2); // (-1..) and (0..) at 8 m
    assert!(voxel_downsample(&[], 0.1).is_empty());
}

#[test]
fn import_voxel_downsample_order_is_sorted_by_key() {
    let pts: Vec<DVec3> = (0..2000)
        .map(|i| {
            let t = i as f64 * 0.731;
            DVec3::new(t.sin() * 5.0, (t * 1.3).cos() * 5.0, (t * 0.7).sin() * 2.0)
        })
        .collect();
    let a = voxel_downsample(&pts, 0.5);
    let b = voxel_downsample(&pts, 0.5);
    assert_eq!(a, b);
    let keys: Vec<(i64, i64, i64)> = a
        .iter()
        .map(|p| {
            let c = (*p / 0.5).floor();
            (c.x as i64, c.y as i64, c.z as i64)
        })
        .collect();
    assert!(
        keys.windows(2).all(|w| w[0] < w[1]),
        "not sorted / not one per voxel"
    );
    assert!(a.len() < pts.len());
}

#[test]
#[should_panic(expected = "voxel_m")]
fn import_voxel_downsample_rejects_bad_size() {
    voxel_downsample(&[DVec3::ZERO], 0.0);
}

#[test]
fn import_half_floats_decode() {
    assert_eq!(f16_to_f64(0x3c00), 1.0);
    assert_eq!(f16_to_f64(0xc000), -2.0);
    assert_eq!(f16_to_f64(0x3555), 0.333251953125);
    assert_eq!(f16_to_f64(0x0001), 2f64.powi(-24));
    assert_eq!(f16_to_f64(0x7c00), f64::INFINITY);
    assert!(f16_to_f64(0x7e00).is_nan());
    // Through a PCD with F2 coordinates.
    let mut b = b"FIELDS x y z\nSIZE 2 2 2\nTYPE F F F\nPOINTS 2\nDATA binary\n".to_vec();
    for h in [0x3c00u16, 0xc000, 0x0000, 0x7e00, 0x3c00, 0x3c00] {
        b.extend_from_slice(&h.to_le_bytes());
    }
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "half.pcd", &b);
    let (m, st) = read_pcd_stats(&f).unwrap();
    assert_eq!(m.points, vec![DVec3::new(1.0, -2.0, 0.0)]);
    assert_eq!(st.dropped, 1);
}
