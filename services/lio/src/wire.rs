//! The LIO estimate as wire messages: `lio/odometry` and `lio/registered`.

use aeos_types::{Odometry, RegisteredScan, WorldPoint, SCAN_MAX_POINTS};
use glam::DVec3;

use crate::odometry::LioEstimate;
use crate::propagation::block;

/// `Odometry::status` values.
pub mod status {
    /// The first scan: the map was started, the pose is the IMU's.
    pub const MAP_STARTED: u32 = 0;
    /// The update converged.
    pub const CONVERGED: u32 = 1;
    /// The update stopped at its iteration bound.
    pub const NOT_CONVERGED: u32 = 2;
}

/// A weak direction marks each covariance axis it leans on by more than this.
const WEAK_AXIS_SHARE: f64 = 0.5;

/// Writes `estimate` into `out` (trace left to the caller): pose, world velocity, the 6x6
/// (rotation, position) block of the error-state covariance and the degenerate axes.
pub fn write_odometry(estimate: &LioEstimate, out: &mut Odometry) {
    let state = &estimate.state;
    let q = state.rotation.quaternion();
    out.time_ns = estimate.time_ns;
    out.position = [state.position.x, state.position.y, state.position.z];
    out.orientation = [q.i, q.j, q.k, q.w];
    out.velocity = [state.velocity.x, state.velocity.y, state.velocity.z];
    let order = [
        block::ROTATION,
        block::ROTATION + 1,
        block::ROTATION + 2,
        block::POSITION,
        block::POSITION + 1,
        block::POSITION + 2,
    ];
    for (row, &r) in order.iter().enumerate() {
        for (col, &c) in order.iter().enumerate() {
            out.covariance[row * 6 + col] = estimate.covariance[(r, c)];
        }
    }
    out.degenerate_mask = 0;
    out.status = status::MAP_STARTED;
    if let Some(update) = &estimate.update {
        out.status = if update.converged {
            status::CONVERGED
        } else {
            status::NOT_CONVERGED
        };
        for direction in &update.weak_directions[..update.degenerate_count.min(6)] {
            for (axis, component) in direction.iter().enumerate() {
                if component.abs() > WEAK_AXIS_SHARE {
                    out.degenerate_mask |= 1 << axis;
                }
            }
        }
    }
}

/// Writes world-frame points into `out` (trace left to the caller); at most
/// `SCAN_MAX_POINTS`, returns how many were written.
pub fn write_registered(
    time_ns: u64,
    points_in_world: impl Iterator<Item = DVec3>,
    out: &mut RegisteredScan,
) -> usize {
    out.time_ns = time_ns;
    let mut len = 0;
    for (slot, p) in out.points.iter_mut().zip(points_in_world) {
        *slot = WorldPoint {
            x: p.x as f32,
            y: p.y as f32,
            z: p.z as f32,
            intensity: 0.0,
        };
        len += 1;
    }
    out.len = len as u32;
    debug_assert!(len <= SCAN_MAX_POINTS);
    len
}
