//! PCD (Point Cloud Library) reader: header v0.5–v0.7; DATA ascii, binary and
//! binary_compressed (LZF, field-major).

use std::path::Path;

use glam::DVec3;

use super::{
    lzf, next_line, parse_ascii, read_file, Collector, ImportError, PointMap, ReadStats, Scalar,
};

/// Reads a PCD file. Fields x, y and z are required (any F/I/U type; the first element
/// if COUNT > 1); a field named `intensity` fills [`PointMap::intensity`]; other fields
/// are skipped. VIEWPOINT is parsed but not applied (as PCL does when loading).
pub fn read_pcd(path: &Path) -> Result<PointMap, ImportError> {
    read_pcd_stats(path).map(|(m, _)| m)
}

pub(crate) fn read_pcd_stats(path: &Path) -> Result<(PointMap, ReadStats), ImportError> {
    let buf = read_file(path)?;
    let header = parse_header(path, &buf)?;
    let data = buf.get(header.data_offset..).unwrap_or(&[]);
    let layout = Layout::new(&header);
    let cap_hint = |bytes_per_point: usize| {
        (header.points as usize).min(data.len() / bytes_per_point.max(1) + 1)
    };
    let mut col = Collector::new(cap_hint(layout.record), layout.intensity.is_some());
    match header.data {
        DataKind::Ascii => read_ascii(path, &header, &layout, data, &mut col)?,
        DataKind::Binary => read_binary(path, &header, &layout, data, &mut col)?,
        DataKind::BinaryCompressed => read_compressed(path, &header, &layout, data, &mut col)?,
    }
    col.finish(path, header.points)
}

/// Largest COUNT accepted (PCL's biggest descriptors have a few hundred); with at most
/// 8 bytes a value and a field name per value this bounds the record size.
const MAX_COUNT: usize = 1 << 20;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DataKind {
    Ascii,
    Binary,
    BinaryCompressed,
}

#[derive(Debug, Clone)]
struct Field {
    name: String,
    scalar: Scalar,
    count: usize,
}

#[derive(Debug)]
struct Header {
    fields: Vec<Field>,
    points: u64,
    data: DataKind,
    /// Line number of the DATA line (1-based).
    data_line: usize,
    /// Byte offset of the first data byte (after the DATA line).
    data_offset: usize,
}

/// Where x, y, z and intensity sit in a point record.
struct Layout {
    /// Bytes per point (sum of SIZE x COUNT).
    record: usize,
    /// (field index, byte offset in the record, value index in an ascii line) of x, y, z.
    xyz: [(usize, usize, usize); 3],
    intensity: Option<(usize, usize, usize)>,
    /// Byte offset of each field in the record.
    offsets: Vec<usize>,
    /// Values per ascii line.
    values: usize,
}

impl Layout {
    fn new(h: &Header) -> Layout {
        let mut offsets = Vec::with_capacity(h.fields.len());
        let mut value_index = Vec::with_capacity(h.fields.len());
        let (mut off, mut vi) = (0usize, 0usize);
        for f in &h.fields {
            offsets.push(off);
            value_index.push(vi);
            off += f.scalar.size() * f.count;
            vi += f.count;
        }
        let find = |name: &str| {
            h.fields
                .iter()
                .position(|f| f.name == name)
                .map(|i| (i, offsets[i], value_index[i]))
        };
        // parse_header guarantees x, y and z exist.
        let xyz = [
            find("x").unwrap_or((0, 0, 0)),
            find("y").unwrap_or((0, 0, 0)),
            find("z").unwrap_or((0, 0, 0)),
        ];
        Layout {
            record: off,
            xyz,
            intensity: find("intensity"),
            offsets,
            values: vi,
        }
    }
}

fn parse_header(path: &Path, buf: &[u8]) -> Result<Header, ImportError> {
    let err = |line: usize, kw: &str, msg: String| {
        ImportError::format(path, format!("header line {line} ({kw}): {msg}"))
    };
    let mut fields: Option<(usize, Vec<String>)> = None;
    let mut sizes: Option<(usize, Vec<usize>)> = None;
    let mut types: Option<(usize, Vec<char>)> = None;
    let mut counts: Option<(usize, Vec<usize>)> = None;
    let mut width: Option<(usize, u64)> = None;
    let mut height: Option<(usize, u64)> = None;
    let mut points: Option<(usize, u64)> = None;
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let (data, data_line) = loop {
        let Some((raw, next)) = next_line(buf, pos) else {
            return Err(ImportError::format(
                path,
                format!("header ends after line {line_no} without a DATA line (not a PCD file?)"),
            ));
        };
        pos = next;
        line_no += 1;
        let text = String::from_utf8_lossy(raw);
        let line = text.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut toks = line.split_whitespace();
        let kw = toks.next().unwrap_or("");
        let vals: Vec<&str> = toks.collect();
        let uints = |kw: &str, what: &str| -> Result<Vec<u64>, ImportError> {
            vals.iter()
                .map(|v| {
                    v.parse::<u64>()
                        .map_err(|_| err(line_no, kw, format!("'{v}' is not a valid {what}")))
                })
                .collect()
        };
        let one = |kw: &str| -> Result<u64, ImportError> {
            let v = uints(kw, "count")?;
            match v.as_slice() {
                [n] => Ok(*n),
                _ => Err(err(
                    line_no,
                    kw,
                    format!("expected 1 value, found {}", v.len()),
                )),
            }
        };
        match kw {
            "VERSION" => {}
            "FIELDS" | "COLUMNS" => {
                if vals.is_empty() {
                    return Err(err(line_no, kw, "no field names".to_string()));
                }
                fields = Some((line_no, vals.iter().map(|s| s.to_string()).collect()));
            }
            "SIZE" => {
                let v = uints(kw, "size")?;
                sizes = Some((line_no, v.into_iter().map(|n| n as usize).collect()));
            }
            "TYPE" => {
                let mut t = Vec::with_capacity(vals.len());
                for v in &vals {
                    match *v {
                        "F" | "I" | "U" => t.push(v.chars().next().unwrap_or('F')),
                        _ => {
                            return Err(err(
                                line_no,
                                kw,
                                format!("'{v}' is not a type (expected F, I or U)"),
                            ))
                        }
                    }
                }
                types = Some((line_no, t));
            }
            "COUNT" => {
                let v = uints(kw, "count")?;
                if let Some(i) = v.iter().position(|&c| c == 0) {
                    return Err(err(line_no, kw, format!("count {} is 0", i + 1)));
                }
                counts = Some((line_no, v.into_iter().map(|n| n as usize).collect()));
            }
            "WIDTH" => width = Some((line_no, one(kw)?)),
            "HEIGHT" => height = Some((line_no, one(kw)?)),
            "POINTS" => points = Some((line_no, one(kw)?)),
            "VIEWPOINT" => {
                let ok = vals.len() == 7 && vals.iter().all(|v| v.parse::<f64>().is_ok());
                if !ok {
                    return Err(err(
                        line_no,
                        kw,
                        format!(
                            "expected 7 numbers (tx ty tz qw qx qy qz), found '{}'",
                            vals.join(" ")
                        ),
                    ));
                }
                if vals != ["0", "0", "0", "1", "0", "0", "0"] {
                    tracing::debug!(path = %path.display(), viewpoint = %vals.join(" "),
                        "PCD VIEWPOINT is not identity; points are returned as stored");
                }
            }
            "DATA" => {
                let kind = match vals.first().map(|s| s.to_ascii_lowercase()).as_deref() {
                    Some("ascii") => DataKind::Ascii,
                    Some("binary") => DataKind::Binary,
                    Some("binary_compressed") => DataKind::BinaryCompressed,
                    Some(other) => {
                        return Err(err(
                            line_no,
                            kw,
                            format!(
                                "unknown data type '{other}' (expected ascii, binary or binary_compressed)"
                            ),
                        ))
                    }
                    None => return Err(err(line_no, kw, "no data type".to_string())),
                };
                break (kind, line_no);
            }
            other => {
                tracing::debug!(path = %path.display(), line = line_no, keyword = other,
                    "unknown PCD header keyword ignored");
            }
        }
    };

    let missing = |kw: &str| err(data_line, "DATA", format!("no {kw} line before DATA"));
    let (fields_line, names) = fields.ok_or_else(|| missing("FIELDS"))?;
    let (size_line, sizes) = sizes.ok_or_else(|| missing("SIZE"))?;
    let (type_line, types) = types.ok_or_else(|| missing("TYPE"))?;
    let n = names.len();
    if sizes.len() != n {
        return Err(err(
            size_line,
            "SIZE",
            format!("{} sizes for {n} fields", sizes.len()),
        ));
    }
    if types.len() != n {
        return Err(err(
            type_line,
            "TYPE",
            format!("{} types for {n} fields", types.len()),
        ));
    }
    let counts_line = counts.as_ref().map(|(l, _)| *l);
    let counts = match counts {
        Some((l, c)) if c.len() != n => {
            return Err(err(
                l,
                "COUNT",
                format!("{} counts for {n} fields", c.len()),
            ))
        }
        Some((_, c)) => c,
        None => vec![1; n],
    };
    let mut out_fields = Vec::with_capacity(n);
    for i in 0..n {
        let scalar = match (types[i], sizes[i]) {
            ('F', 2) => Scalar::F16,
            ('F', 4) => Scalar::F32,
            ('F', 8) => Scalar::F64,
            ('I', 1) => Scalar::I8,
            ('I', 2) => Scalar::I16,
            ('I', 4) => Scalar::I32,
            ('I', 8) => Scalar::I64,
            ('U', 1) => Scalar::U8,
            ('U', 2) => Scalar::U16,
            ('U', 4) => Scalar::U32,
            ('U', 8) => Scalar::U64,
            (t, s) => {
                return Err(err(
                    type_line,
                    "TYPE",
                    format!(
                        "field '{}' has TYPE {t} with SIZE {s}, which is not a valid pair",
                        names[i]
                    ),
                ))
            }
        };
        out_fields.push(Field {
            name: names[i].clone(),
            scalar,
            count: counts[i],
        });
    }
    // Bound COUNT so that no size computed from the record can overflow.
    for (i, f) in out_fields.iter().enumerate() {
        if f.count > MAX_COUNT {
            return Err(err(
                counts_line.unwrap_or(data_line),
                "COUNT",
                format!(
                    "field '{}' has COUNT {}, more than {MAX_COUNT}",
                    names[i], f.count
                ),
            ));
        }
    }
    for axis in ["x", "y", "z"] {
        if !out_fields.iter().any(|f| f.name == axis) {
            return Err(err(
                fields_line,
                "FIELDS",
                format!("no field '{axis}' (fields: {})", names.join(" ")),
            ));
        }
    }
    let wh = match (width, height) {
        (Some((_, w)), Some((_, h))) => w.checked_mul(h),
        (Some((_, w)), None) => Some(w),
        _ => None,
    };
    let points = match (points, wh) {
        (Some((l, p)), Some(wh)) if p != wh => {
            return Err(err(
                l,
                "POINTS",
                format!("POINTS {p} but WIDTH x HEIGHT = {wh}"),
            ))
        }
        (Some((_, p)), _) => p,
        (None, Some(wh)) => wh,
        (None, None) => return Err(missing("POINTS or WIDTH")),
    };
    Ok(Header {
        fields: out_fields,
        points,
        data,
        data_line,
        data_offset: pos,
    })
}

fn read_ascii(
    path: &Path,
    h: &Header,
    l: &Layout,
    data: &[u8],
    col: &mut Collector,
) -> Result<(), ImportError> {
    let mut pos = 0usize;
    let mut line_no = h.data_line;
    let mut i = 0u64;
    let wanted: Vec<(usize, Scalar)> = l
        .xyz
        .iter()
        .chain(l.intensity.iter())
        .map(|&(f, _, v)| (v, h.fields[f].scalar))
        .collect();
    let mut vals = [0f64; 4];
    let mut toks: Vec<&str> = Vec::with_capacity(l.values.min(1024));
    while i < h.points {
        let Some((raw, next)) = next_line(data, pos) else {
            return Err(ImportError::format(
                path,
                format!(
                    "truncated: ascii data has {i} of {} points (file ends at line {line_no})",
                    h.points
                ),
            ));
        };
        pos = next;
        line_no += 1;
        let Ok(text) = std::str::from_utf8(raw) else {
            return Err(ImportError::format(
                path,
                format!("line {line_no} (point {i}): not ascii text"),
            ));
        };
        toks.clear();
        toks.extend(text.split_whitespace());
        if toks.is_empty() {
            continue;
        }
        if toks.len() != l.values {
            return Err(ImportError::format(
                path,
                format!(
                    "line {line_no} (point {i}): {} values, expected {}",
                    toks.len(),
                    l.values
                ),
            ));
        }
        for (slot, &(vi, sc)) in wanted.iter().enumerate() {
            let tok = toks[vi];
            vals[slot] = parse_ascii(sc, tok).ok_or_else(|| {
                let name = ["x", "y", "z", "intensity"][slot];
                ImportError::format(
                    path,
                    format!("line {line_no} (point {i}), field '{name}': '{tok}' is not a number"),
                )
            })?;
        }
        col.push(DVec3::new(vals[0], vals[1], vals[2]), vals[3] as f32);
        i += 1;
    }
    Ok(())
}

/// Checks that `data` holds `points` records of `record` bytes; returns the byte count.
fn check_size(
    path: &Path,
    h: &Header,
    l: &Layout,
    available: usize,
    what: &str,
) -> Result<usize, ImportError> {
    let need = (h.points as u128) * (l.record as u128);
    if (available as u128) < need {
        let have = available / l.record.max(1);
        return Err(ImportError::format(
            path,
            format!(
                "truncated: {what} has {have} of {} points ({available} bytes from byte {}, need {need} = {} x {} bytes)",
                h.points, h.data_offset, h.points, l.record
            ),
        ));
    }
    // need <= available <= usize::MAX
    Ok(need as usize)
}

fn read_binary(
    path: &Path,
    h: &Header,
    l: &Layout,
    data: &[u8],
    col: &mut Collector,
) -> Result<(), ImportError> {
    let need = check_size(path, h, l, data.len(), "binary data")?;
    if need < data.len() {
        tracing::debug!(path = %path.display(), extra = data.len() - need,
            "PCD binary data has bytes after the last point");
    }
    let sc = |k: usize| h.fields[l.xyz[k].0].scalar;
    let (sx, sy, sz) = (sc(0), sc(1), sc(2));
    let (ox, oy, oz) = (l.xyz[0].1, l.xyz[1].1, l.xyz[2].1);
    let inten = l.intensity.map(|(f, o, _)| (h.fields[f].scalar, o));
    for (i, rec) in data[..need].chunks_exact(l.record).enumerate() {
        let get = |s: Scalar, o: usize| {
            rec.get(o..)
                .and_then(|b| s.decode(b, false))
                .ok_or_else(|| {
                    ImportError::format(path, format!("point {i}: record shorter than its fields"))
                })
        };
        let p = DVec3::new(get(sx, ox)?, get(sy, oy)?, get(sz, oz)?);
        let it = match inten {
            Some((s, o)) => get(s, o)? as f32,
            None => 0.0,
        };
        col.push(p, it);
    }
    Ok(())
}

fn read_compressed(
    path: &Path,
    h: &Header,
    l: &Layout,
    data: &[u8],
    col: &mut Collector,
) -> Result<(), ImportError> {
    let base = h.data_offset;
    let sizes: [u8; 8] = data
        .get(..8)
        .and_then(|b| b.try_into().ok())
        .ok_or_else(|| {
            ImportError::format(
                path,
                format!(
                    "truncated: binary_compressed: {} bytes after the header at byte {base}, need 8 for the sizes",
                    data.len()
                ),
            )
        })?;
    let comp = u32::from_le_bytes([sizes[0], sizes[1], sizes[2], sizes[3]]) as usize;
    let uncomp = u32::from_le_bytes([sizes[4], sizes[5], sizes[6], sizes[7]]) as usize;
    let cdata = data.get(8..8usize.saturating_add(comp)).ok_or_else(|| {
        ImportError::format(
            path,
            format!(
                "truncated: binary_compressed: compressed size {comp} but only {} bytes follow byte {}",
                data.len() - 8,
                base + 8
            ),
        )
    })?;
    let need = (h.points as u128) * (l.record as u128);
    if uncomp as u128 != need {
        return Err(ImportError::format(
            path,
            format!(
                "binary_compressed: uncompressed size {uncomp} (byte {}) but POINTS {} x {} bytes = {need}",
                base + 4,
                h.points,
                l.record
            ),
        ));
    }
    let raw = lzf::decompress(cdata, uncomp).map_err(|e| {
        ImportError::format(
            path,
            format!(
                "binary_compressed: {} (run at byte {})",
                e.what,
                base + 8 + e.at
            ),
        )
    })?;
    let n = h.points as usize; // n * record == uncomp fits in usize
                               // Field-major: field f's values for all points start at n * offset_f.
    let column = |k: usize| {
        let f = l.xyz[k].0;
        (
            h.fields[f].scalar,
            n * l.offsets[f],
            h.fields[f].scalar.size() * h.fields[f].count,
        )
    };
    let cols = [column(0), column(1), column(2)];
    let inten = l.intensity.map(|(f, _, _)| {
        (
            h.fields[f].scalar,
            n * l.offsets[f],
            h.fields[f].scalar.size() * h.fields[f].count,
        )
    });
    let get = |(s, start, stride): (Scalar, usize, usize), i: usize| {
        raw.get(start + i * stride..)
            .and_then(|b| s.decode(b, false))
            .ok_or_else(|| {
                ImportError::format(
                    path,
                    format!("binary_compressed: point {i} outside the data"),
                )
            })
    };
    for i in 0..n {
        let p = DVec3::new(get(cols[0], i)?, get(cols[1], i)?, get(cols[2], i)?);
        let it = match inten {
            Some(c) => get(c, i)? as f32,
            None => 0.0,
        };
        col.push(p, it);
    }
    Ok(())
}
