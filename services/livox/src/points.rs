//! Point payloads: Cartesian points in i32 millimetres (`LivoxLidarCartesianHighRawPoint`,
//! 14 bytes) or i16 centimetres (`LivoxLidarCartesianLowRawPoint`, 8 bytes), each with a
//! reflectivity and a tag byte. A point with no return is sent as the origin.

use aeos_types::RawLidarPoint;

use crate::header::DataType;

/// Decodes the points of `data_type` in `payload` into `out`; point `i` is at
/// `base_ns + i * interval_ns` after the output packet's time. The caller has checked the
/// sizes.
pub fn decode(
    data_type: DataType,
    payload: &[u8],
    base_ns: u64,
    interval_ns: u64,
    out: &mut [RawLidarPoint],
) {
    let item = data_type.item_len();
    for (i, (bytes, point)) in payload.chunks_exact(item).zip(out.iter_mut()).enumerate() {
        let (x, y, z, rest) = match data_type {
            DataType::CartesianLow => {
                let cm =
                    |at: usize| f64::from(i16::from_le_bytes([bytes[at], bytes[at + 1]])) * 1e-2;
                (cm(0), cm(2), cm(4), &bytes[6..8])
            }
            _ => {
                let mm = |at: usize| {
                    let mut b = [0u8; 4];
                    b.copy_from_slice(&bytes[at..at + 4]);
                    f64::from(i32::from_le_bytes(b)) * 1e-3
                };
                (mm(0), mm(4), mm(8), &bytes[12..14])
            }
        };
        *point = RawLidarPoint {
            x: x as f32,
            y: y as f32,
            z: z as f32,
            intensity: f32::from(rest[0]),
            offset_ns: (base_ns + i as u64 * interval_ns).min(u64::from(u32::MAX)) as u32,
            tag: u32::from(rest[1]),
        };
    }
}

/// Encodes `points` as `data_type` into `out` (which holds exactly their bytes). Coordinates
/// are rounded to the unit and clamped to its range; NaN becomes the origin (no return).
pub fn encode(data_type: DataType, points: &[RawLidarPoint], out: &mut [u8]) {
    let item = data_type.item_len();
    for (point, bytes) in points.iter().zip(out.chunks_exact_mut(item)) {
        let finite = point.x.is_finite() && point.y.is_finite() && point.z.is_finite();
        let coordinates = if finite {
            [point.x, point.y, point.z]
        } else {
            [0.0; 3]
        };
        let reflectivity = point.intensity.clamp(0.0, 255.0).round() as u8;
        let tag = point.tag.min(255) as u8;
        match data_type {
            DataType::CartesianLow => {
                for (k, c) in coordinates.iter().enumerate() {
                    let cm = (f64::from(*c) * 100.0)
                        .round()
                        .clamp(f64::from(i16::MIN), f64::from(i16::MAX))
                        as i16;
                    bytes[2 * k..2 * k + 2].copy_from_slice(&cm.to_le_bytes());
                }
                bytes[6] = reflectivity;
                bytes[7] = tag;
            }
            _ => {
                for (k, c) in coordinates.iter().enumerate() {
                    let mm = (f64::from(*c) * 1000.0)
                        .round()
                        .clamp(f64::from(i32::MIN), f64::from(i32::MAX))
                        as i32;
                    bytes[4 * k..4 * k + 4].copy_from_slice(&mm.to_le_bytes());
                }
                bytes[12] = reflectivity;
                bytes[13] = tag;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(x: f32, y: f32, z: f32) -> RawLidarPoint {
        RawLidarPoint {
            x,
            y,
            z,
            intensity: 100.0,
            offset_ns: 0,
            tag: 0x12,
        }
    }

    #[test]
    fn points_come_back_within_half_a_unit() {
        let points = [point(1.2344, -70.0006, 0.0), point(-0.004, 12.5, -3.333)];
        for (data_type, unit) in [
            (DataType::CartesianHigh, 1e-3),
            (DataType::CartesianLow, 1e-2),
        ] {
            let mut bytes = vec![0u8; points.len() * data_type.item_len()];
            encode(data_type, &points, &mut bytes);
            let mut back = [bytemuck::Zeroable::zeroed(); 2];
            decode(data_type, &bytes, 0, 5000, &mut back);
            for (a, b) in points.iter().zip(&back) {
                for (u, v) in [(a.x, b.x), (a.y, b.y), (a.z, b.z)] {
                    assert!(f64::from((u - v).abs()) <= unit / 2.0 + 1e-6, "{u} -> {v}");
                }
                assert_eq!(b.intensity, 100.0);
                assert_eq!(b.tag, 0x12);
            }
            assert_eq!((back[0].offset_ns, back[1].offset_ns), (0, 5000));
        }
    }

    #[test]
    fn millimetres_are_little_endian_i32() {
        let mut bytes = [0u8; 14];
        encode(
            DataType::CartesianHigh,
            &[point(1.0, -0.002, 0.0)],
            &mut bytes,
        );
        assert_eq!(bytes[0..4], 1000i32.to_le_bytes());
        assert_eq!(bytes[4..8], (-2i32).to_le_bytes());
        assert_eq!(bytes[12..14], [100, 0x12]);
    }

    #[test]
    fn nan_and_far_points_do_not_wrap() {
        let mut bytes = [0u8; 16];
        encode(
            DataType::CartesianLow,
            &[point(f32::NAN, 0.0, 1.0), point(1e6, -1e6, 0.0)],
            &mut bytes,
        );
        let mut back = [bytemuck::Zeroable::zeroed(); 2];
        decode(DataType::CartesianLow, &bytes, 0, 0, &mut back);
        assert_eq!((back[0].x, back[0].z), (0.0, 0.0));
        assert!(back[1].x > 327.0 && back[1].y < -327.0);
    }
}
