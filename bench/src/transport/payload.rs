//! The message sent: a full scan that the receiver can check without knowing more.

use aeos_types::{LidarScan, ScanPoint, Stage, SCAN_MAX_POINTS};

/// Writes message `seq` with `points` cheap deterministic points (everything but the
/// `Source` stamp, which is taken just before the send).
pub(super) fn fill_scan(scan: &mut LidarScan, seq: u64, points: usize) {
    let n = points.min(SCAN_MAX_POINTS);
    scan.trace.seq = seq;
    scan.trace.origin_time_ns = seq * 100_000_000;
    scan.start_time_ns = scan.trace.origin_time_ns;
    scan.end_time_ns = scan.start_time_ns + 100_000_000;
    scan.sensor_id = 1;
    scan.len = n as u32;
    let tag = seq as f32;
    for (i, p) in scan.points[..n].iter_mut().enumerate() {
        *p = ScanPoint {
            x: i as f32,
            y: tag,
            z: 1.0,
            intensity: (i & 0xff) as f32,
            offset_ns: i as u32 * 4_000,
            rotor_angle: 0.5,
        };
    }
}

/// Reads what [`fill_scan`] wrote that a receiver can check without knowing more: the
/// length, the `Source` stamp, and the sequence tag of the first and the last point (the
/// header's two cache lines, the first point's and the last point's: see [`RECEIVER_READS`](super::RECEIVER_READS)).
pub(super) fn check_scan(scan: &LidarScan, points: usize) -> Result<(), String> {
    let n = points.min(SCAN_MAX_POINTS);
    if scan.len as usize != n {
        return Err(format!("len {} instead of {n}", scan.len));
    }
    if let Some(first) = scan.points().first() {
        let expected_y = scan.trace.seq as f32;
        if first.x != 0.0 || first.y != expected_y || first.offset_ns != 0 {
            return Err(format!(
                "first point {first:?} is not the one written (x 0, y {expected_y})"
            ));
        }
    }
    if let Some(last) = scan.points().last() {
        let expected_x = (n - 1) as f32;
        let expected_y = scan.trace.seq as f32;
        if last.x != expected_x || last.y != expected_y || last.offset_ns != (n as u32 - 1) * 4_000
        {
            return Err(format!(
                "last point {last:?} is not the one written (x {expected_x}, y {expected_y})"
            ));
        }
    }
    if scan.trace.stamp_of(Stage::Source).is_none() {
        return Err("no Source stamp".to_string());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_filled_scan_passes_its_check_and_a_stale_one_does_not() {
        let mut scan: Box<LidarScan> = bytemuck::zeroed_box();
        fill_scan(&mut scan, 42, SCAN_MAX_POINTS);
        assert!(check_scan(&scan, SCAN_MAX_POINTS).is_err(), "no stamp yet");
        scan.trace.stamp(Stage::Source, 1);
        check_scan(&scan, SCAN_MAX_POINTS).expect("valid");
        scan.trace.seq = 43;
        assert!(check_scan(&scan, SCAN_MAX_POINTS).is_err());
        scan.trace.seq = 42;
        scan.points[0].y = 41.0;
        assert!(
            check_scan(&scan, SCAN_MAX_POINTS).is_err(),
            "stale first point"
        );
        scan.points[0].y = 42.0;
        check_scan(&scan, SCAN_MAX_POINTS).expect("valid again");
        assert!(check_scan(&scan, 100).is_err());
    }
}
