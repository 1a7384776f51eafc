//! PLY reader: ascii, binary_little_endian and binary_big_endian; reads the `vertex`
//! element (skipping any element before it, ignoring those after it).

use std::path::Path;

use glam::DVec3;

use super::{
    next_line, parse_ascii, read_file, Collector, ImportError, PointMap, ReadStats, Scalar,
};

/// Reads the vertices of a PLY file. Properties x, y and z are required (any scalar type);
/// a property named `intensity`, `scalar_intensity` or `reflectance` (case-insensitive)
/// fills [`PointMap::intensity`]; other properties, list properties included, are skipped.
pub fn read_ply(path: &Path) -> Result<PointMap, ImportError> {
    read_ply_stats(path).map(|(m, _)| m)
}

pub(crate) fn read_ply_stats(path: &Path) -> Result<(PointMap, ReadStats), ImportError> {
    let buf = read_file(path)?;
    let h = parse_header(path, &buf)?;
    let data = buf.get(h.data_offset..).unwrap_or(&[]);
    let Some(vi) = h.elements.iter().position(|e| e.name == "vertex") else {
        return Err(ImportError::format(path, "header has no 'element vertex'"));
    };
    let v = &h.elements[vi];
    let prop = |name: &str| v.props.iter().position(|p| p.name == name);
    let mut xyz = [0usize; 3];
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        xyz[k] = prop(axis).ok_or_else(|| {
            let names: Vec<&str> = v.props.iter().map(|p| p.name.as_str()).collect();
            ImportError::format(
                path,
                format!(
                    "header line {}: element vertex has no property '{axis}' (properties: {})",
                    v.line,
                    names.join(" ")
                ),
            )
        })?;
    }
    let intensity = v.props.iter().position(|p| {
        let n = p.name.to_ascii_lowercase();
        n == "intensity" || n == "scalar_intensity" || n == "reflectance"
    });
    let roles = Roles { xyz, intensity };
    let min_stride = v
        .props
        .iter()
        .map(|p| p.kind.min_size())
        .sum::<usize>()
        .max(1);
    let cap = (v.count as usize).min(data.len() / min_stride + 1);
    let mut col = Collector::new(cap, intensity.is_some());
    match h.format {
        Format::Ascii => read_ascii(path, &h, vi, &roles, data, &mut col)?,
        Format::Binary { big_endian } => {
            read_binary(path, &h, vi, &roles, data, big_endian, &mut col)?
        }
    }
    col.finish(path, v.count)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Ascii,
    Binary { big_endian: bool },
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

impl Kind {
    fn min_size(self) -> usize {
        match self {
            Kind::Scalar(s) => s.size(),
            Kind::List { count, .. } => count.size(),
        }
    }
}

#[derive(Debug, Clone)]
struct Prop {
    name: String,
    kind: Kind,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Prop>,
    /// Header line of the `element` line.
    line: usize,
}

#[derive(Debug)]
struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Line number of `end_header`.
    end_line: usize,
    data_offset: usize,
}

/// Which vertex properties are x, y, z and intensity.
struct Roles {
    xyz: [usize; 3],
    intensity: Option<usize>,
}

fn scalar(name: &str) -> Option<Scalar> {
    Some(match name {
        "char" | "int8" => Scalar::I8,
        "uchar" | "uint8" => Scalar::U8,
        "short" | "int16" => Scalar::I16,
        "ushort" | "uint16" => Scalar::U16,
        "int" | "int32" => Scalar::I32,
        "uint" | "uint32" => Scalar::U32,
        "float" | "float32" => Scalar::F32,
        "double" | "float64" => Scalar::F64,
        // Not in the PLY spec, but written by some tools.
        "int64" => Scalar::I64,
        "uint64" => Scalar::U64,
        _ => return None,
    })
}

fn parse_header(path: &Path, buf: &[u8]) -> Result<Header, ImportError> {
    let err = |line: usize, msg: String| {
        let hint = if buf.windows(10).any(|w| w == b"end_header") {
            ""
        } else {
            " (the file has no end_header line)"
        };
        ImportError::format(path, format!("header line {line}: {msg}{hint}"))
    };
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let mut format: Option<Format> = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some((raw, next)) = next_line(buf, pos) else {
            return Err(ImportError::format(
                path,
                format!("missing end_header: header ends at line {line_no} without one"),
            ));
        };
        pos = next;
        line_no += 1;
        let text = String::from_utf8_lossy(raw);
        let line = text.trim();
        if line_no == 1 {
            if line != "ply" {
                return Err(err(
                    1,
                    "not a PLY file: first line is not 'ply'".to_string(),
                ));
            }
            continue;
        }
        let toks: Vec<&str> = line.split_whitespace().collect();
        match toks.as_slice() {
            [] => continue,
            ["comment", ..] | ["obj_info", ..] => continue,
            ["end_header"] => break,
            ["format", f, _version] => {
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::Binary { big_endian: false },
                    "binary_big_endian" => Format::Binary { big_endian: true },
                    other => return Err(err(line_no, format!("unknown format '{other}'"))),
                });
            }
            ["element", name, count] => {
                let count = count.parse::<u64>().map_err(|_| {
                    err(line_no, format!("element {name}: '{count}' is not a count"))
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                    line: line_no,
                });
            }
            ["property", "list", ct, it, name] => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| err(line_no, "property before any element".to_string()))?;
                let count = scalar(ct)
                    .filter(|s| !matches!(s, Scalar::F32 | Scalar::F64))
                    .ok_or_else(|| {
                        err(
                            line_no,
                            format!("property {name}: bad list count type '{ct}'"),
                        )
                    })?;
                let item = scalar(it)
                    .ok_or_else(|| err(line_no, format!("property {name}: unknown type '{it}'")))?;
                el.props.push(Prop {
                    name: name.to_string(),
                    kind: Kind::List { count, item },
                });
            }
            ["property", ty, name] => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| err(line_no, "property before any element".to_string()))?;
                let s = scalar(ty)
                    .ok_or_else(|| err(line_no, format!("property {name}: unknown type '{ty}'")))?;
                el.props.push(Prop {
                    name: name.to_string(),
                    kind: Kind::Scalar(s),
                });
            }
            _ => {
                let shown: String = line.chars().take(60).collect();
                return Err(err(line_no, format!("not a PLY header line: '{shown}'")));
            }
        }
    }
    let format = format.ok_or_else(|| {
        ImportError::format(
            path,
            format!("header has no 'format' line (end_header at line {line_no})"),
        )
    })?;
    Ok(Header {
        format,
        elements,
        end_line: line_no,
        data_offset: pos,
    })
}

fn read_binary(
    path: &Path,
    h: &Header,
    vi: usize,
    roles: &Roles,
    data: &[u8],
    be: bool,
    col: &mut Collector,
) -> Result<(), ImportError> {
    let base = h.data_offset;
    let mut pos = 0usize;
    // Skip the elements before the vertices.
    for el in h.elements[..vi].iter().filter(|e| !e.props.is_empty()) {
        for item in 0..el.count {
            for p in &el.props {
                let n = match p.kind {
                    Kind::Scalar(s) => s.size(),
                    Kind::List { count, item: it } => {
                        let c = data.get(pos..).and_then(|b| count.decode(b, be));
                        let c = c.ok_or_else(|| {
                            ImportError::format(
                                path,
                                format!(
                                    "truncated: element {} ends at {item} of {} (byte {})",
                                    el.name,
                                    el.count,
                                    base + pos
                                ),
                            )
                        })?;
                        if c < 0.0 {
                            return Err(ImportError::format(
                                path,
                                format!(
                                    "element {} {item}, property {}: negative list count {c} at byte {}",
                                    el.name, p.name, base + pos
                                ),
                            ));
                        }
                        count
                            .size()
                            .saturating_add((c as usize).saturating_mul(it.size()))
                    }
                };
                if data.len() - pos < n {
                    return Err(ImportError::format(
                        path,
                        format!(
                            "truncated: element {} ends at {item} of {} (byte {})",
                            el.name,
                            el.count,
                            base + pos
                        ),
                    ));
                }
                pos += n;
            }
        }
    }
    let v = &h.elements[vi];
    // Byte offset of each property in a vertex, while there is no list before it.
    let fixed: Option<Vec<usize>> = {
        let mut offs = Vec::with_capacity(v.props.len());
        let mut off = 0usize;
        let mut ok = true;
        for p in &v.props {
            offs.push(off);
            match p.kind {
                Kind::Scalar(s) => off += s.size(),
                Kind::List { .. } => ok = false,
            }
        }
        offs.push(off);
        ok.then_some(offs)
    };
    let scal = |k: usize| match v.props[k].kind {
        Kind::Scalar(s) => Some(s),
        Kind::List { .. } => None,
    };
    let list_err = |k: usize| {
        ImportError::format(
            path,
            format!(
                "header line {}: vertex property '{}' is a list",
                v.line, v.props[k].name
            ),
        )
    };
    let sx = scal(roles.xyz[0]).ok_or_else(|| list_err(roles.xyz[0]))?;
    let sy = scal(roles.xyz[1]).ok_or_else(|| list_err(roles.xyz[1]))?;
    let sz = scal(roles.xyz[2]).ok_or_else(|| list_err(roles.xyz[2]))?;
    let si = match roles.intensity {
        Some(k) => Some(scal(k).ok_or_else(|| list_err(k))?),
        None => None,
    };
    let truncated = |i: u64| {
        ImportError::format(
            path,
            format!(
                "truncated: {i} of {} vertices (data ends at byte {})",
                v.count,
                base + data.len()
            ),
        )
    };
    if let Some(offs) = fixed {
        // Fixed-size vertices: one bounds check for them all.
        let stride = offs[v.props.len()].max(1);
        let avail = (data.len() - pos) / stride;
        if (avail as u64) < v.count {
            return Err(truncated(avail as u64));
        }
        let n = v.count as usize;
        let (ox, oy, oz) = (offs[roles.xyz[0]], offs[roles.xyz[1]], offs[roles.xyz[2]]);
        let oi = roles.intensity.map(|k| offs[k]);
        for (i, rec) in data[pos..pos + n * stride].chunks_exact(stride).enumerate() {
            let get = |s: Scalar, o: usize| {
                rec.get(o..)
                    .and_then(|b| s.decode(b, be))
                    .ok_or_else(|| truncated(i as u64))
            };
            let p = DVec3::new(get(sx, ox)?, get(sy, oy)?, get(sz, oz)?);
            let it = match (si, oi) {
                (Some(s), Some(o)) => get(s, o)? as f32,
                _ => 0.0,
            };
            col.push(p, it);
        }
        return Ok(());
    }
    // Vertices with list properties: walk each one.
    let mut vals = vec![0f64; v.props.len()];
    for i in 0..v.count {
        for (k, p) in v.props.iter().enumerate() {
            let b = data.get(pos..).unwrap_or(&[]);
            match p.kind {
                Kind::Scalar(s) => {
                    vals[k] = s.decode(b, be).ok_or_else(|| truncated(i))?;
                    pos += s.size();
                }
                Kind::List { count, item } => {
                    let c = count.decode(b, be).ok_or_else(|| truncated(i))?;
                    if c < 0.0 {
                        return Err(ImportError::format(
                            path,
                            format!(
                                "vertex {i}, property {}: negative list count {c} at byte {}",
                                p.name,
                                base + pos
                            ),
                        ));
                    }
                    let n = count
                        .size()
                        .saturating_add((c as usize).saturating_mul(item.size()));
                    if b.len() < n {
                        return Err(truncated(i));
                    }
                    pos += n;
                }
            }
        }
        let p = DVec3::new(vals[roles.xyz[0]], vals[roles.xyz[1]], vals[roles.xyz[2]]);
        col.push(p, roles.intensity.map_or(0.0, |k| vals[k] as f32));
    }
    Ok(())
}

fn read_ascii(
    path: &Path,
    h: &Header,
    vi: usize,
    roles: &Roles,
    data: &[u8],
    col: &mut Collector,
) -> Result<(), ImportError> {
    let mut pos = 0usize;
    let mut line_no = h.end_line;
    // Next non-blank line, as tokens.
    let next_tokens = |pos: &mut usize, line_no: &mut usize| -> Option<Vec<String>> {
        loop {
            let (raw, next) = next_line(data, *pos)?;
            *pos = next;
            *line_no += 1;
            let text = String::from_utf8_lossy(raw);
            let toks: Vec<String> = text.split_whitespace().map(str::to_string).collect();
            if !toks.is_empty() {
                return Some(toks);
            }
        }
    };
    for el in h.elements[..vi].iter().filter(|e| !e.props.is_empty()) {
        for item in 0..el.count {
            if next_tokens(&mut pos, &mut line_no).is_none() {
                return Err(ImportError::format(
                    path,
                    format!(
                        "truncated: element {} ends at {item} of {} (line {line_no})",
                        el.name, el.count
                    ),
                ));
            }
        }
    }
    let v = &h.elements[vi];
    let mut vals = vec![0f64; v.props.len()];
    for i in 0..v.count {
        let Some(toks) = next_tokens(&mut pos, &mut line_no) else {
            return Err(ImportError::format(
                path,
                format!(
                    "truncated: {i} of {} vertices (file ends at line {line_no})",
                    v.count
                ),
            ));
        };
        let mut t = 0usize;
        for (k, p) in v.props.iter().enumerate() {
            let tok = |t: usize| {
                toks.get(t).ok_or_else(|| {
                    ImportError::format(
                        path,
                        format!(
                            "line {line_no} (vertex {i}): {} values, too few for property '{}'",
                            toks.len(),
                            p.name
                        ),
                    )
                })
            };
            let num = |sc: Scalar, s: &String| {
                parse_ascii(sc, s).ok_or_else(|| {
                    ImportError::format(
                        path,
                        format!(
                            "line {line_no} (vertex {i}), property '{}': '{s}' is not a number",
                            p.name
                        ),
                    )
                })
            };
            match p.kind {
                Kind::Scalar(sc) => {
                    vals[k] = num(sc, tok(t)?)?;
                    t += 1;
                }
                Kind::List { count, .. } => {
                    let c = num(count, tok(t)?)?;
                    if !(c >= 0.0) {
                        return Err(ImportError::format(
                            path,
                            format!(
                                "line {line_no} (vertex {i}), property '{}': bad list count {c}",
                                p.name
                            ),
                        ));
                    }
                    t = t.saturating_add(1).saturating_add(c as usize);
                }
            }
        }
        if t > toks.len() {
            return Err(ImportError::format(
                path,
                format!(
                    "line {line_no} (vertex {i}): {} values, its lists need {t}",
                    toks.len()
                ),
            ));
        }
        let p = DVec3::new(vals[roles.xyz[0]], vals[roles.xyz[1]], vals[roles.xyz[2]]);
        col.push(p, roles.intensity.map_or(0.0, |k| vals[k] as f32));
    }
    Ok(())
}
