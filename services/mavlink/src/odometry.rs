//! `ODOMETRY` (#331) from one `lio/odometry` message: the frames of [`crate::frames`], a
//! quality from the LIO's degeneracy report, and a reset counter that counts the LIO's
//! re-initialisations.

use aeos_lio::wire::status;
use aeos_types::Odometry;
use glam::{DQuat, DVec3};
use mavlink::dialects::common::{MavEstimatorType, MavFrame, ODOMETRY_DATA};

use crate::frames;

/// Quality for an estimate that has failed (MAVLink: "-1 = odometry has failed").
pub const QUALITY_FAILED: i8 = -1;
/// Quality with no degenerate direction.
pub const QUALITY_BEST: i8 = 100;
/// The lowest quality of an estimate that has not failed (MAVLink: "1 = worst quality";
/// 0 means "unknown").
pub const QUALITY_WORST: i8 = 1;

/// The estimator type we declare: VIO. PX4's `handle_message_odometry` publishes
/// `vehicle_visual_odometry` (what EKF2 fuses) only for UNKNOWN, NAIVE, VISION and VIO;
/// `MAV_ESTIMATOR_TYPE_LIDAR` falls to "unsupported" and the message is dropped.
pub const ESTIMATOR_TYPE: MavEstimatorType = MavEstimatorType::MAV_ESTIMATOR_TYPE_VIO;

/// Why the reset counter moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResetCause {
    /// The LIO started a new map (`status::MAP_STARTED` after earlier estimates).
    MapRestarted,
    /// The estimate's time went backwards (a restarted LIO or a rewound replay).
    TimeWentBack,
    /// The position jumped farther than `reset_jump_m` from where the velocity predicts.
    PoseJump,
}

/// Counts the LIO's resets. There is no reset counter on the wire: a new map
/// (`status::MAP_STARTED`, which only the first scan into an empty map carries), a time that
/// goes back, or a position jump beyond the velocity's prediction each count as one.
#[derive(Debug, Clone)]
pub struct ResetCounter {
    counter: u8,
    jump_m: f64,
    last: Option<(u64, DVec3, DVec3)>,
}

impl ResetCounter {
    pub fn new(jump_m: f64) -> Self {
        Self {
            counter: 0,
            jump_m,
            last: None,
        }
    }

    pub fn value(&self) -> u8 {
        self.counter
    }

    /// Takes the next estimate; returns the cause when it counts as a reset.
    pub fn observe(&mut self, odometry: &Odometry) -> Option<ResetCause> {
        let position = DVec3::from(odometry.position);
        let velocity = DVec3::from(odometry.velocity);
        let cause = match self.last {
            None => None,
            Some(_) if odometry.status == status::MAP_STARTED => Some(ResetCause::MapRestarted),
            Some((time_ns, _, _)) if odometry.time_ns <= time_ns => Some(ResetCause::TimeWentBack),
            Some((time_ns, last_position, last_velocity)) => {
                let dt = (odometry.time_ns - time_ns) as f64 * 1e-9;
                let predicted = last_position + last_velocity * dt;
                let jump = (position - predicted).length();
                // A NaN jump (a bad estimate) is no reset; quality says it failed.
                (jump > self.jump_m).then_some(ResetCause::PoseJump)
            }
        };
        if position.is_finite() && velocity.is_finite() {
            self.last = Some((odometry.time_ns, position, velocity));
        }
        if cause.is_some() {
            self.counter = self.counter.wrapping_add(1);
        }
        cause
    }
}

/// Quality 1..=100 from the LIO's report, or -1 when the estimate has failed: 100 less
/// `penalty` per degenerate direction, halved when the update stopped at its iteration
/// bound. A non-finite pose or an unknown status is a failure.
pub fn quality(odometry: &Odometry, penalty: u8) -> i8 {
    let norm = odometry
        .orientation
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt();
    let finite = odometry.position.iter().all(|x| x.is_finite()) && norm.is_finite() && norm > 1e-9;
    let known = matches!(
        odometry.status,
        status::MAP_STARTED | status::CONVERGED | status::NOT_CONVERGED
    );
    if !finite || !known {
        return QUALITY_FAILED;
    }
    let degenerate = (odometry.degenerate_mask & 0b11_1111).count_ones() as i32;
    let mut q = i32::from(QUALITY_BEST) - degenerate * i32::from(penalty);
    if odometry.status == status::NOT_CONVERGED {
        q /= 2;
    }
    q.clamp(i32::from(QUALITY_WORST), i32::from(QUALITY_BEST)) as i8
}

/// Builds `ODOMETRY` messages from `lio/odometry`, keeping the reset count between them.
#[derive(Debug, Clone)]
pub struct OdometryEncoder {
    resets: ResetCounter,
    degenerate_quality_penalty: u8,
}

impl OdometryEncoder {
    pub fn new(reset_jump_m: f64, degenerate_quality_penalty: u8) -> Self {
        Self {
            resets: ResetCounter::new(reset_jump_m),
            degenerate_quality_penalty,
        }
    }

    pub fn reset_counter(&self) -> u8 {
        self.resets.value()
    }

    /// The `ODOMETRY` for `odometry`, stamped `time_usec` (already in the time base the
    /// link uses). Unknown parts are NaN, as the message allows: the angular rate (not on
    /// our wire), the velocity covariance (not on our wire: all 21 NaN, so PX4 falls back
    /// to `EKF2_EVV_NOISE`), and whatever is not finite in the estimate.
    pub fn encode(&mut self, odometry: &Odometry, time_usec: u64) -> ODOMETRY_DATA {
        if let Some(cause) = self.resets.observe(odometry) {
            tracing::info!(
                "mavlink: LIO reset ({cause:?}) at {} ns: reset_counter -> {}",
                odometry.time_ns,
                self.resets.value()
            );
        }
        let [qx, qy, qz, qw] = odometry.orientation;
        let world_from_body = DQuat::from_xyzw(qx, qy, qz, qw);
        let attitude = frames::orientation_in_local_frd(world_from_body);
        let position = frames::position_in_local_frd(DVec3::from(odometry.position));
        let velocity = match attitude {
            Some(_) => frames::velocity_in_body_frd(
                world_from_body.normalize(),
                DVec3::from(odometry.velocity),
            ),
            None => DVec3::NAN,
        };
        let q = attitude.map_or([f32::NAN; 4], |q| {
            [q.w as f32, q.x as f32, q.y as f32, q.z as f32]
        });
        let pose_covariance = frames::pose_covariance_urt(&odometry.covariance)
            .map_or([f32::NAN; 21], |urt| urt.map(|c| c as f32));
        ODOMETRY_DATA {
            time_usec,
            x: position.x as f32,
            y: position.y as f32,
            z: position.z as f32,
            q,
            vx: velocity.x as f32,
            vy: velocity.y as f32,
            vz: velocity.z as f32,
            rollspeed: f32::NAN,
            pitchspeed: f32::NAN,
            yawspeed: f32::NAN,
            pose_covariance,
            velocity_covariance: [f32::NAN; 21],
            frame_id: MavFrame::MAV_FRAME_LOCAL_FRD,
            child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
            reset_counter: self.resets.value(),
            estimator_type: ESTIMATOR_TYPE,
            quality: quality(odometry, self.degenerate_quality_penalty),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bytemuck::Zeroable;

    fn odometry(time_s: f64, position: [f64; 3], velocity: [f64; 3]) -> Odometry {
        let mut o = Odometry::zeroed();
        o.time_ns = (time_s * 1e9) as u64;
        o.position = position;
        o.orientation = [0.0, 0.0, 0.0, 1.0];
        o.velocity = velocity;
        o.status = status::CONVERGED;
        for i in 0..6 {
            o.covariance[i * 7] = 0.01;
        }
        o
    }

    #[test]
    fn quality_falls_per_degenerate_direction() {
        let mut o = odometry(1.0, [0.0; 3], [0.0; 3]);
        assert_eq!(quality(&o, 15), 100);
        o.degenerate_mask = 0b00_1000; // position x
        assert_eq!(quality(&o, 15), 85);
        o.degenerate_mask = 0b11_1000; // the whole position
        assert_eq!(quality(&o, 15), 55);
        o.degenerate_mask = 0b11_1111;
        assert_eq!(quality(&o, 15), 10);
        o.degenerate_mask = 0b11_1111;
        assert_eq!(
            quality(&o, 20),
            QUALITY_WORST,
            "never 0 (unknown) while valid"
        );
        o.degenerate_mask = 0;
        o.status = status::NOT_CONVERGED;
        assert_eq!(quality(&o, 15), 50);
    }

    #[test]
    fn a_failed_estimate_has_quality_minus_one() {
        let mut o = odometry(1.0, [0.0; 3], [0.0; 3]);
        o.position[1] = f64::NAN;
        assert_eq!(quality(&o, 15), QUALITY_FAILED);
        let mut o = odometry(1.0, [0.0; 3], [0.0; 3]);
        o.status = 77;
        assert_eq!(quality(&o, 15), QUALITY_FAILED);
    }

    #[test]
    fn the_reset_counter_counts_restarts_rewinds_and_jumps_only() {
        let mut encoder = OdometryEncoder::new(1.0, 15);
        let mut first = odometry(1.0, [0.0; 3], [1.0, 0.0, 0.0]);
        first.status = status::MAP_STARTED;
        assert_eq!(
            encoder.encode(&first, 0).reset_counter,
            0,
            "the first map is no reset"
        );
        // Moving at 1 m/s for 0.1 s: 0.1 m on, as predicted.
        let next = odometry(1.1, [0.1, 0.0, 0.0], [1.0, 0.0, 0.0]);
        assert_eq!(encoder.encode(&next, 0).reset_counter, 0);
        // Fast but consistent with the velocity: still no reset.
        let fast = odometry(1.2, [0.1 + 0.9, 0.0, 0.0], [9.0, 0.0, 0.0]);
        assert_eq!(encoder.encode(&fast, 0).reset_counter, 0);
        // 3 m sideways in 0.1 s with no velocity to explain it.
        let jump = odometry(1.3, [1.9, 3.0, 0.0], [9.0, 0.0, 0.0]);
        assert_eq!(encoder.encode(&jump, 0).reset_counter, 1);
        // The LIO restarts: a new map at the origin.
        let mut restarted = odometry(1.4, [0.0; 3], [0.0; 3]);
        restarted.status = status::MAP_STARTED;
        assert_eq!(encoder.encode(&restarted, 0).reset_counter, 2);
        // Time going back.
        let rewound = odometry(0.5, [0.0; 3], [0.0; 3]);
        assert_eq!(encoder.encode(&rewound, 0).reset_counter, 3);
        let steady = odometry(0.6, [0.0; 3], [0.0; 3]);
        assert_eq!(encoder.encode(&steady, 0).reset_counter, 3);
    }

    #[test]
    fn the_reset_counter_wraps() {
        let mut counter = ResetCounter::new(1.0);
        counter.observe(&odometry(0.0, [0.0; 3], [0.0; 3]));
        for i in 1..=256u32 {
            let mut o = odometry(f64::from(i), [0.0; 3], [0.0; 3]);
            o.status = status::MAP_STARTED;
            assert_eq!(counter.observe(&o), Some(ResetCause::MapRestarted));
        }
        assert_eq!(counter.value(), 0);
    }

    #[test]
    fn the_message_carries_px4s_frames_and_our_motion() {
        let mut encoder = OdometryEncoder::new(1.0, 15);
        // Yaw +90 (left), 2 m ahead and 1 m up, moving along the world's +y at 3 m/s.
        let mut o = odometry(2.0, [2.0, 0.5, 1.0], [0.0, 3.0, 0.0]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        o.orientation = [0.0, 0.0, h, h];
        o.degenerate_mask = 0b100; // rotation z
        let m = encoder.encode(&o, 1234);
        assert_eq!(m.time_usec, 1234);
        assert_eq!(m.frame_id, MavFrame::MAV_FRAME_LOCAL_FRD);
        assert_eq!(m.child_frame_id, MavFrame::MAV_FRAME_BODY_FRD);
        assert_eq!(m.estimator_type, MavEstimatorType::MAV_ESTIMATOR_TYPE_VIO);
        assert_eq!((m.x, m.y, m.z), (2.0, -0.5, -1.0));
        // Yaw -90 about z down: w = cos(-45), z = sin(-45).
        let expect = [h as f32, 0.0, 0.0, -h as f32];
        for (a, b) in m.q.iter().zip(expect) {
            assert!((a - b).abs() < 1e-6, "{:?}", m.q);
        }
        // Facing +y and moving along +y: forward in the body.
        assert!((m.vx - 3.0).abs() < 1e-6 && m.vy.abs() < 1e-6 && m.vz.abs() < 1e-6);
        assert!(m.rollspeed.is_nan() && m.pitchspeed.is_nan() && m.yawspeed.is_nan());
        assert!(m.velocity_covariance[0].is_nan());
        assert_eq!(m.pose_covariance[0], 0.01);
        assert_eq!(m.quality, 85);
        assert_eq!(m.reset_counter, 0);
    }

    #[test]
    fn a_broken_estimate_goes_out_as_failed_with_nan_fields() {
        let mut encoder = OdometryEncoder::new(1.0, 15);
        let mut o = odometry(1.0, [0.0; 3], [0.0; 3]);
        o.orientation = [0.0; 4];
        o.covariance[0] = f64::INFINITY;
        let m = encoder.encode(&o, 0);
        assert!(m.q.iter().all(|x| x.is_nan()));
        assert!(m.vx.is_nan());
        assert!(m.pose_covariance.iter().all(|x| x.is_nan()));
        assert_eq!(m.quality, QUALITY_FAILED);
    }
}
