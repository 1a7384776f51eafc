//! The IMU payload (`LivoxLidarImuRawPoint`): gyro x, y, z in rad/s, then acceleration x,
//! y, z in g, six little-endian f32, in the LiDAR's frame.

use aeos_types::{AccelUnit, GyroUnit, RawImu, STANDARD_GRAVITY_M_S2};

pub const IMU_PAYLOAD_LEN: usize = 24;

fn f32_at(bytes: &[u8], at: usize) -> f32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    f32::from_le_bytes(b)
}

/// Decodes a sample taken at `time_ns` into `out`, in the sensor's units (g, rad/s).
pub fn decode(payload: &[u8; IMU_PAYLOAD_LEN], time_ns: u64, out: &mut RawImu) {
    out.time_ns = time_ns;
    for k in 0..3 {
        out.gyro[k] = f64::from(f32_at(payload, 4 * k));
        out.accel[k] = f64::from(f32_at(payload, 12 + 4 * k));
    }
    out.accel_unit = AccelUnit::StandardGravity as u32;
    out.gyro_unit = GyroUnit::RadiansPerSecond as u32;
}

/// Encodes `sample` as the sensor sends it: g and rad/s as f32.
pub fn encode(sample: &RawImu, out: &mut [u8; IMU_PAYLOAD_LEN]) {
    let accel_scale = if sample.accel_unit == AccelUnit::StandardGravity as u32 {
        1.0
    } else {
        1.0 / STANDARD_GRAVITY_M_S2
    };
    let gyro_scale = if sample.gyro_unit == GyroUnit::DegreesPerSecond as u32 {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    for k in 0..3 {
        let gyro = (sample.gyro[k] * gyro_scale) as f32;
        let accel = (sample.accel[k] * accel_scale) as f32;
        out[4 * k..4 * k + 4].copy_from_slice(&gyro.to_le_bytes());
        out[12 + 4 * k..16 + 4 * k].copy_from_slice(&accel.to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gyro_comes_first_and_acceleration_is_in_g() {
        let mut sample: RawImu = bytemuck::Zeroable::zeroed();
        sample.accel = [0.0, 0.0, STANDARD_GRAVITY_M_S2];
        sample.gyro = [0.5, 0.0, -1.0];
        let mut bytes = [0u8; IMU_PAYLOAD_LEN];
        encode(&sample, &mut bytes);
        assert_eq!(bytes[0..4], 0.5f32.to_le_bytes());
        assert_eq!(bytes[20..24], 1.0f32.to_le_bytes());
        let mut back: RawImu = bytemuck::Zeroable::zeroed();
        decode(&bytes, 42, &mut back);
        assert_eq!(back.time_ns, 42);
        assert_eq!(back.accel, [0.0, 0.0, 1.0]);
        assert_eq!(back.gyro, [0.5, 0.0, -1.0]);
        assert_eq!(back.accel_unit, AccelUnit::StandardGravity as u32);
    }
}
