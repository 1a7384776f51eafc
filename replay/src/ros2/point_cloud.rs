//! `sensor_msgs/msg/PointCloud2` with any field layout, read into timed points: x, y, z, an
//! optional intensity and tag, and each point's time by the driver's convention.

use crate::ros2::msgs::{PointCloud2, PointField};

/// How a point's time field gives its time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PointTime {
    /// Nanoseconds after the header stamp (Ouster `t`, Livox `offset_time`).
    OffsetNs,
    /// Microseconds after the header stamp.
    OffsetUs,
    /// Seconds after (or, negative, before) the header stamp (Velodyne `time`).
    OffsetS,
    /// Nanoseconds since the epoch (livox_ros_driver2's `timestamp`, a float64).
    AbsoluteNs,
    /// Seconds since the epoch (Hesai `timestamp`).
    AbsoluteS,
    /// No time field: every point at the header stamp (no deskew is possible).
    Stamp,
}

impl PointTime {
    pub const NAMES: &'static str =
        "offset-ns, offset-us, offset-s, absolute-ns, absolute-s, stamp";

    pub fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "offset-ns" => Self::OffsetNs,
            "offset-us" => Self::OffsetUs,
            "offset-s" => Self::OffsetS,
            "absolute-ns" => Self::AbsoluteNs,
            "absolute-s" => Self::AbsoluteS,
            "stamp" => Self::Stamp,
            _ => return None,
        })
    }
}

/// The time fields recognised without being told, and their conventions. A `timestamp`
/// float64 is in ns (livox_ros_driver2) or s (Hesai), whichever is nearer the header stamp.
pub const KNOWN_TIME_FIELDS: [(&str, PointTime); 4] = [
    ("timestamp", PointTime::AbsoluteNs),
    ("t", PointTime::OffsetNs),
    ("offset_time", PointTime::OffsetNs),
    ("time", PointTime::OffsetS),
];

/// One return, in the sensor frame, at its time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedPoint {
    pub time_ns: u64,
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub intensity: f32,
    pub tag: u32,
}

/// Why a PointCloud2 was refused; each names the field or number at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CloudError {
    #[error("no field {0:?} (the cloud has: {1})")]
    MissingField(&'static str, String),
    #[error("no time field (looked for timestamp, t, offset_time, time; the cloud has: {0}); pass --point-time stamp to put every point at the header stamp")]
    MissingTime(String),
    #[error("field {name:?} has datatype {datatype}, which is not a PointField type (1..8)")]
    BadDatatype { name: String, datatype: u8 },
    #[error("field {name:?} ends at byte {end}, past point_step {point_step}")]
    FieldPastStep {
        name: String,
        end: usize,
        point_step: usize,
    },
    #[error("is_bigendian is set: big-endian clouds are not read")]
    BigEndian,
    #[error("point_step is 0")]
    ZeroStep,
    #[error("row_step {row_step} is less than width {width} x point_step {point_step}")]
    RowTooShort {
        row_step: usize,
        width: usize,
        point_step: usize,
    },
    #[error("data is {got} bytes, less than row_step {row_step} x height {height}")]
    DataTooShort {
        got: usize,
        row_step: usize,
        height: usize,
    },
    #[error("header.stamp is not a time (sec {sec}, nanosec {nanosec})")]
    BadStamp { sec: i32, nanosec: u32 },
}

#[derive(Debug, Clone, Copy)]
struct FieldReader {
    offset: usize,
    datatype: u8,
}

impl FieldReader {
    /// A float32 field's value (the common case, read without widening).
    #[inline(always)]
    fn read_f32(self, point: &[u8]) -> f32 {
        let at = &point[self.offset..self.offset + 4];
        f32::from_le_bytes([at[0], at[1], at[2], at[3]])
    }

    fn size(datatype: u8) -> Option<usize> {
        Some(match datatype {
            1 | 2 => 1,
            3 | 4 => 2,
            5..=7 => 4,
            8 => 8,
            _ => return None,
        })
    }

    /// The value at this field of `point`, which the layout has checked is long enough.
    #[inline(always)]
    fn read(self, point: &[u8]) -> f64 {
        if self.datatype == 7 {
            return f64::from(self.read_f32(point));
        }
        let at = &point[self.offset..];
        match self.datatype {
            1 => f64::from(at[0] as i8),
            2 => f64::from(at[0]),
            3 => f64::from(i16::from_le_bytes([at[0], at[1]])),
            4 => f64::from(u16::from_le_bytes([at[0], at[1]])),
            5 => f64::from(i32::from_le_bytes([at[0], at[1], at[2], at[3]])),
            6 => f64::from(u32::from_le_bytes([at[0], at[1], at[2], at[3]])),
            7 => f64::from(f32::from_le_bytes([at[0], at[1], at[2], at[3]])),
            _ => f64::from_le_bytes([at[0], at[1], at[2], at[3], at[4], at[5], at[6], at[7]]),
        }
    }
}

/// Where each field of a cloud is, checked against its `point_step`.
#[derive(Debug, Clone, Copy)]
pub struct CloudLayout {
    x: FieldReader,
    y: FieldReader,
    z: FieldReader,
    intensity: Option<FieldReader>,
    tag: Option<FieldReader>,
    time: Option<(FieldReader, PointTime)>,
}

/// What was skipped in one cloud.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CloudSkips {
    /// Points with a coordinate that is NaN or infinite, and the first such field.
    pub non_finite: usize,
    pub non_finite_field: Option<&'static str>,
    /// Points whose time is not a time (NaN, or before the epoch).
    pub bad_time: usize,
}

impl CloudLayout {
    /// Finds the fields. `time` picks the time field's convention (`None`: by the field's
    /// name, [`KNOWN_TIME_FIELDS`]); `time_field` names it when it has another name.
    pub fn of(
        cloud: &PointCloud2<'_>,
        time: Option<PointTime>,
        time_field: Option<&str>,
    ) -> Result<Self, CloudError> {
        if cloud.is_bigendian {
            return Err(CloudError::BigEndian);
        }
        let point_step = cloud.point_step as usize;
        if point_step == 0 {
            return Err(CloudError::ZeroStep);
        }
        let names = || {
            cloud
                .fields
                .iter()
                .map(|f| f.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let reader = |field: &PointField| -> Result<FieldReader, CloudError> {
            let size =
                FieldReader::size(field.datatype).ok_or_else(|| CloudError::BadDatatype {
                    name: field.name.clone(),
                    datatype: field.datatype,
                })?;
            let end = field.offset as usize + size;
            if end > point_step {
                return Err(CloudError::FieldPastStep {
                    name: field.name.clone(),
                    end,
                    point_step,
                });
            }
            Ok(FieldReader {
                offset: field.offset as usize,
                datatype: field.datatype,
            })
        };
        let find = |name: &str| cloud.fields.iter().find(|f| f.name == name);
        let required = |name: &'static str| -> Result<FieldReader, CloudError> {
            reader(find(name).ok_or_else(|| CloudError::MissingField(name, names()))?)
        };
        let optional = |candidates: &[&str]| -> Result<Option<FieldReader>, CloudError> {
            candidates
                .iter()
                .find_map(|name| find(name))
                .map(reader)
                .transpose()
        };
        let time = match (time, time_field) {
            (Some(PointTime::Stamp), _) => None,
            (_, Some(name)) => {
                let field = find(name).ok_or_else(|| CloudError::MissingField("time", names()))?;
                Some((reader(field)?, time.unwrap_or(PointTime::OffsetNs)))
            }
            (_, None) => {
                let known = KNOWN_TIME_FIELDS
                    .iter()
                    .find_map(|(name, convention)| find(name).map(|f| (f, *convention)))
                    .ok_or_else(|| CloudError::MissingTime(names()))?;
                let convention = time.unwrap_or(known.1);
                Some((reader(known.0)?, convention))
            }
        };
        Ok(Self {
            x: required("x")?,
            y: required("y")?,
            z: required("z")?,
            intensity: optional(&["intensity", "reflectivity", "i"])?,
            tag: optional(&["tag", "ring"])?,
            time,
        })
    }

    /// Appends the cloud's points to `out` in their order; returns what was skipped.
    pub fn read_points(
        &self,
        cloud: &PointCloud2<'_>,
        out: &mut Vec<TimedPoint>,
    ) -> Result<CloudSkips, CloudError> {
        let stamp = cloud.header.stamp;
        let stamp_ns = stamp.to_ns().ok_or(CloudError::BadStamp {
            sec: stamp.sec,
            nanosec: stamp.nanosec,
        })?;
        let point_step = cloud.point_step as usize;
        let (width, height, row_step) = (
            cloud.width as usize,
            cloud.height as usize,
            cloud.row_step as usize,
        );
        if row_step < width.saturating_mul(point_step) {
            return Err(CloudError::RowTooShort {
                row_step,
                width,
                point_step,
            });
        }
        if width == 0 || height == 0 {
            // No points; and no walk over 4 billion empty rows (found by the fuzzer).
            return Ok(CloudSkips::default());
        }
        if cloud.data.len() < row_step.saturating_mul(height) {
            return Err(CloudError::DataTooShort {
                got: cloud.data.len(),
                row_step,
                height,
            });
        }
        let absolute_s = match self.time {
            Some((field, PointTime::AbsoluteNs)) if field.datatype == 8 && width * height > 0 => {
                // A float64 `timestamp` in seconds (Hesai) or ns (Livox): whichever puts the
                // first point nearer the header stamp.
                let value = field.read(&cloud.data[..point_step]);
                let stamp = stamp_ns as f64;
                (value * 1e9 - stamp).abs() < (value - stamp).abs()
            }
            _ => false,
        };
        let mut skips = CloudSkips::default();
        let time = self.time.map(|(field, convention)| {
            let convention = if absolute_s {
                PointTime::AbsoluteS
            } else {
                convention
            };
            (field, convention)
        });
        let xyz_f32 = [self.x, self.y, self.z].iter().all(|f| f.datatype == 7);
        out.reserve(width * height);
        for row in 0..height {
            let row_bytes = &cloud.data[row * row_step..][..width * point_step];
            for point in row_bytes.chunks_exact(point_step) {
                let (x, y, z) = if xyz_f32 {
                    (
                        self.x.read_f32(point),
                        self.y.read_f32(point),
                        self.z.read_f32(point),
                    )
                } else {
                    (
                        self.x.read(point) as f32,
                        self.y.read(point) as f32,
                        self.z.read(point) as f32,
                    )
                };
                if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                    skips.non_finite += 1;
                    skips.non_finite_field.get_or_insert(if !x.is_finite() {
                        "x"
                    } else if !y.is_finite() {
                        "y"
                    } else {
                        "z"
                    });
                    continue;
                }
                let time_ns = match time {
                    None => Some(stamp_ns),
                    // Ouster's `t` and Livox's `offset_time`: integral ns after the stamp.
                    Some((field, PointTime::OffsetNs)) if field.datatype == 6 => {
                        let at = &point[field.offset..field.offset + 4];
                        Some(stamp_ns + u64::from(u32::from_le_bytes([at[0], at[1], at[2], at[3]])))
                    }
                    Some((field, convention)) => {
                        point_time(stamp_ns, field.read(point), convention)
                    }
                };
                let Some(time_ns) = time_ns else {
                    skips.bad_time += 1;
                    continue;
                };
                out.push(TimedPoint {
                    time_ns,
                    x,
                    y,
                    z,
                    intensity: self.intensity.map_or(0.0, |f| f.read(point) as f32),
                    tag: self.tag.map_or(0, |f| f.read(point) as u32),
                });
            }
        }
        Ok(skips)
    }
}

/// A point's time from its field's value. The value is scaled to ns and rounded to an
/// integer before an offset is added to the stamp, so that the stamp (1.7e18 ns, beyond a
/// double's integers) stays exact.
#[inline(always)]
fn point_time(stamp_ns: u64, value: f64, convention: PointTime) -> Option<u64> {
    let (scale, absolute) = match convention {
        PointTime::OffsetNs => (1.0, false),
        PointTime::OffsetUs => (1e3, false),
        PointTime::OffsetS => (1e9, false),
        PointTime::AbsoluteNs => (1.0, true),
        PointTime::AbsoluteS => (1e9, true),
        PointTime::Stamp => return Some(stamp_ns),
    };
    let ns = value * scale;
    if !(ns.abs() < 9.0e18) {
        return None;
    }
    // Adding a signed half and truncating rounds half away from zero, without a libm call.
    let rounded = (ns + 0.5f64.copysign(ns)) as i64;
    if absolute {
        u64::try_from(rounded).ok()
    } else {
        stamp_ns.checked_add_signed(rounded)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::msgs::{Header, Time};

    fn field(name: &str, offset: u32, datatype: u8) -> PointField {
        PointField {
            name: name.into(),
            offset,
            datatype,
            count: 1,
        }
    }

    /// An Ouster-like cloud: x, y, z f32, t u32 ns after the stamp.
    fn ouster(points: &[(f32, f32, f32, u32)]) -> (Vec<PointField>, Vec<u8>) {
        let mut data = Vec::new();
        for &(x, y, z, t) in points {
            for v in [x, y, z] {
                data.extend_from_slice(&v.to_le_bytes());
            }
            data.extend_from_slice(&t.to_le_bytes());
        }
        let fields = vec![
            field("x", 0, 7),
            field("y", 4, 7),
            field("z", 8, 7),
            field("t", 12, 6),
        ];
        (fields, data)
    }

    fn cloud<'a>(fields: Vec<PointField>, data: &'a [u8], step: u32, n: u32) -> PointCloud2<'a> {
        PointCloud2 {
            header: Header {
                stamp: Time {
                    sec: 10,
                    nanosec: 5,
                },
                frame_id: "os_sensor".into(),
            },
            height: 1,
            width: n,
            fields,
            is_bigendian: false,
            point_step: step,
            row_step: step * n,
            data,
            is_dense: true,
        }
    }

    #[test]
    fn ouster_offsets_are_added_to_the_stamp_exactly() {
        let (fields, data) = ouster(&[
            (1.0, 2.0, 3.0, 0),
            (4.0, f32::NAN, 6.0, 7),
            (7.0, 8.0, 9.0, 99_999_999),
        ]);
        let c = cloud(fields, &data, 16, 3);
        let layout = CloudLayout::of(&c, None, None).unwrap();
        let mut out = Vec::new();
        let skips = layout.read_points(&c, &mut out).unwrap();
        assert_eq!(skips.non_finite, 1);
        assert_eq!(skips.non_finite_field, Some("y"));
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].time_ns, 10_000_000_005);
        assert_eq!(out[1].time_ns, 10_000_000_005 + 99_999_999);
        assert_eq!((out[1].x, out[1].y, out[1].z), (7.0, 8.0, 9.0));
    }

    #[test]
    fn a_cloud_of_empty_rows_has_no_points_whatever_its_height() {
        let (fields, data) = ouster(&[]);
        let mut c = cloud(fields, &data, 16, 0);
        c.height = u32::MAX;
        c.row_step = 0;
        let layout = CloudLayout::of(&c, None, None).unwrap();
        let mut out = Vec::new();
        assert_eq!(
            layout.read_points(&c, &mut out).unwrap(),
            CloudSkips::default()
        );
        assert!(out.is_empty());
    }

    #[test]
    fn bad_layouts_name_their_field() {
        let (fields, data) = ouster(&[(1.0, 2.0, 3.0, 0)]);
        let short_step = cloud(fields.clone(), &data, 12, 1);
        assert_eq!(
            CloudLayout::of(&short_step, None, None).unwrap_err(),
            CloudError::FieldPastStep {
                name: "t".into(),
                end: 16,
                point_step: 12
            }
        );
        let no_z = cloud(fields[..2].to_vec(), &data, 16, 1);
        assert!(matches!(
            CloudLayout::of(&no_z, Some(PointTime::Stamp), None),
            Err(CloudError::MissingField("z", _))
        ));
        let no_time = cloud(fields[..3].to_vec(), &data, 16, 1);
        assert!(matches!(
            CloudLayout::of(&no_time, None, None),
            Err(CloudError::MissingTime(_))
        ));
        let mut big = cloud(fields.clone(), &data, 16, 1);
        big.is_bigendian = true;
        assert_eq!(
            CloudLayout::of(&big, None, None).unwrap_err(),
            CloudError::BigEndian
        );
        let long = cloud(fields, &data, 16, 2);
        let layout = CloudLayout::of(&long, None, None).unwrap();
        assert_eq!(
            layout.read_points(&long, &mut Vec::new()).unwrap_err(),
            CloudError::DataTooShort {
                got: 16,
                row_step: 32,
                height: 1
            }
        );
    }
}
