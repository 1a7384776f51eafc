//! Moving each point of a scan to the body frame at the scan's end.
//!
//! A return `j` is measured in the LiDAR frame at its own time `t_j` and rotor angle
//! `theta_j`. Both the body and the rotor move during a scan, so the points of one scan are
//! in as many different frames as there are points. [`deskew`] brings them all into the
//! body frame at one reference time (normally the scan end):
//!
//! ```text
//! p_B(ref) = T_WB(ref)^-1 * T_WB(t_j) * T_BL(theta_j) * p_L,j
//! T_BL(theta) = body_from_motor_base * Rz(theta) * rotor_from_lidar
//! ```
//!
//! `T_WB(t)` comes from [`BodyMotion`], a short buffer of `world_from_body` poses (from the
//! filter's IMU propagation) interpolated between its samples. Transforms are
//! [`RigidTransform`], the one type the whole workspace uses.

use aeos_types::{LidarScan, Mounting, RigidTransform, ScanPoint};
use glam::{DMat3, DQuat, DVec3};

/// How many poses a [`BodyMotion`] holds (a 0.1 s scan at a 200 Hz propagation needs 21).
pub const BODY_MOTION_CAPACITY: usize = 64;

/// Why [`BodyMotion::push`] refused a sample.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum BodyMotionError {
    #[error("body motion is full ({BODY_MOTION_CAPACITY} samples)")]
    Full,
    #[error("sample time {time_ns} ns is not after the previous sample's {previous_ns} ns")]
    NotIncreasing { time_ns: u64, previous_ns: u64 },
    #[error("sample at {time_ns} ns has a non-finite pose")]
    NonFinite { time_ns: u64 },
    #[error("sample at {time_ns} ns has a rotation quaternion of length {length}, not 1")]
    NotUnit { time_ns: u64, length: f64 },
}

/// The body's motion over a scan, as the filter's IMU propagation gives it: `world_from_body`
/// poses at strictly increasing sample times, interpolated in between (translation linearly,
/// rotation by slerp, i.e. constant velocity and constant angular velocity per interval).
///
/// Outside its samples the motion is extrapolated from the nearest two samples (the first
/// or the last interval continued at its velocities); with a single sample the pose is held.
/// A fixed-capacity buffer: no allocation.
#[derive(Debug, Clone)]
pub struct BodyMotion {
    times: [u64; BODY_MOTION_CAPACITY],
    poses: [RigidTransform; BODY_MOTION_CAPACITY],
    len: usize,
}

impl Default for BodyMotion {
    fn default() -> Self {
        Self::new()
    }
}

impl BodyMotion {
    pub fn new() -> Self {
        Self {
            times: [0; BODY_MOTION_CAPACITY],
            poses: [RigidTransform::IDENTITY; BODY_MOTION_CAPACITY],
            len: 0,
        }
    }

    /// Appends `world_from_body` at `time_ns`. Times must strictly increase; the pose must be
    /// finite with a unit quaternion (within 1e-6).
    pub fn push(
        &mut self,
        time_ns: u64,
        world_from_body: RigidTransform,
    ) -> Result<(), BodyMotionError> {
        if self.len == BODY_MOTION_CAPACITY {
            return Err(BodyMotionError::Full);
        }
        if let Some(&previous_ns) = self.times[..self.len].last() {
            if time_ns <= previous_ns {
                return Err(BodyMotionError::NotIncreasing {
                    time_ns,
                    previous_ns,
                });
            }
        }
        if !world_from_body.is_finite() {
            return Err(BodyMotionError::NonFinite { time_ns });
        }
        let length = world_from_body.rotation.length();
        if (length - 1.0).abs() > 1e-6 {
            return Err(BodyMotionError::NotUnit { time_ns, length });
        }
        self.times[self.len] = time_ns;
        self.poses[self.len] = world_from_body;
        self.len += 1;
        Ok(())
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The samples as `(time_ns, world_from_body)`.
    pub fn samples(&self) -> impl Iterator<Item = (u64, RigidTransform)> + '_ {
        self.times[..self.len]
            .iter()
            .copied()
            .zip(self.poses[..self.len].iter().copied())
    }

    /// `world_from_body` at `time_ns`: a sample exactly at a sample time, interpolated
    /// between samples, extrapolated from the nearest two outside them (held with one
    /// sample). `None` when there are no samples.
    pub fn pose_at(&self, time_ns: u64) -> Option<RigidTransform> {
        let mut cache = SegmentCache::default();
        self.pose_at_cached(time_ns, &mut cache)
            .map(|(pose, _)| pose)
    }

    /// Whether `time_ns` lies outside `[first sample, last sample]` (or there are none).
    pub fn is_outside(&self, time_ns: u64) -> bool {
        self.len == 0 || time_ns < self.times[0] || time_ns > self.times[self.len - 1]
    }

    /// [`BodyMotion::pose_at`] with the interval's precomputation cached across calls (points
    /// of a scan come in time order), and whether the pose was extrapolated.
    fn pose_at_cached(
        &self,
        time_ns: u64,
        cache: &mut SegmentCache,
    ) -> Option<(RigidTransform, bool)> {
        let times = &self.times[..self.len];
        let n = times.len();
        if n == 0 {
            return None;
        }
        let extrapolated = time_ns < times[0] || time_ns > times[n - 1];
        if n == 1 {
            return Some((self.poses[0], extrapolated));
        }
        // Number of samples at or before time_ns.
        let after = times.partition_point(|&t| t <= time_ns);
        if after > 0 && times[after - 1] == time_ns {
            return Some((self.poses[after - 1], false));
        }
        // The interval [i, i + 1] containing time_ns, or the nearest one outside.
        let i = after.saturating_sub(1).min(n - 2);
        if cache.index != Some(i) {
            *cache = SegmentCache::new(
                i,
                times[i],
                times[i + 1],
                &self.poses[i],
                &self.poses[i + 1],
            );
        }
        Some((cache.pose(time_ns), extrapolated))
    }
}

/// One interval's interpolation, precomputed.
#[derive(Debug, Clone, Copy, Default)]
struct SegmentCache {
    index: Option<usize>,
    t0: u64,
    inv_dt: f64,
    q0: DQuat,
    /// Rotation over the interval in the body frame at its start, as a rotation vector.
    omega: DVec3,
    p0: DVec3,
    dp: DVec3,
}

impl SegmentCache {
    fn new(index: usize, t0: u64, t1: u64, a: &RigidTransform, b: &RigidTransform) -> Self {
        let mut delta = a.rotation.inverse() * b.rotation;
        if delta.w < 0.0 {
            delta = -delta; // the short way
        }
        Self {
            index: Some(index),
            t0,
            inv_dt: 1.0 / (t1 - t0) as f64,
            q0: a.rotation,
            omega: log_unit(delta),
            p0: a.translation,
            dp: b.translation - a.translation,
        }
    }

    #[inline]
    fn pose(&self, time_ns: u64) -> RigidTransform {
        let s = (time_ns as i128 - self.t0 as i128) as f64 * self.inv_dt;
        RigidTransform::new(
            self.q0 * DQuat::from_scaled_axis(self.omega * s),
            self.p0 + self.dp * s,
        )
    }
}

/// The rotation vector of a unit quaternion with `w >= 0` (accurate at small angles).
fn log_unit(q: DQuat) -> DVec3 {
    let v = DVec3::new(q.x, q.y, q.z);
    let n = v.length();
    if n == 0.0 {
        return DVec3::ZERO;
    }
    v * (2.0 * n.atan2(q.w) / n)
}

/// What [`deskew`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DeskewStats {
    /// Points written to `out`.
    pub written: usize,
    /// Points skipped because a coordinate, the rotor angle or the result was NaN/infinite.
    pub skipped_nonfinite: usize,
    /// Written points whose time fell outside the motion's samples (pose extrapolated).
    pub extrapolated: usize,
    /// The reference pose itself was extrapolated (reference time outside the samples).
    pub reference_extrapolated: bool,
}

/// Writes each valid point of `scan` (LiDAR frame) into `out` as a point in the BODY frame
/// at time `reference_ns` (normally `scan.end_time_ns`):
/// `p_B(ref) = T_WB(ref)^-1 * T_WB(t_j) * T_BL(theta_j) * p_L,j`, with
/// `t_j = scan.start_time_ns + offset_ns` and `theta_j` the point's `rotor_angle`.
///
/// - `out` is cleared and refilled in scan order (skipped points leave no gap); its capacity
///   is reused, so nothing is allocated once it has held a full scan.
/// - Points whose time falls outside `motion`'s samples are **extrapolated** from the
///   nearest two samples (constant velocity and angular velocity of the first or last
///   interval; the pose is held with a single sample), written, and counted in
///   [`DeskewStats::extrapolated`] — never dropped. The same holds for `reference_ns`
///   ([`DeskewStats::reference_extrapolated`]).
/// - An empty `motion` is taken as a body at rest: the points go through the extrinsics only,
///   and every point and the reference count as extrapolated.
/// - Points with a NaN/infinite coordinate or rotor angle are skipped and counted in
///   [`DeskewStats::skipped_nonfinite`].
///
/// Returns the counts; `stats.written == out.len()`.
pub fn deskew(
    scan: &LidarScan,
    motion: &BodyMotion,
    extrinsics: &Mounting,
    reference_ns: u64,
    out: &mut Vec<DVec3>,
) -> DeskewStats {
    let chain = DeskewChain::new(scan, motion, extrinsics, reference_ns);
    out.clear();
    out.reserve(scan.points().len());
    let mut stats = chain.points_into(scan.points(), out);
    stats.reference_extrapolated = chain.reference_extrapolated;
    stats
}

/// [`deskew`] with the second half of the points done on another rayon thread into
/// `second_half` and appended to `out`: the same points in the same order.
pub fn deskew_in_two(
    scan: &LidarScan,
    motion: &BodyMotion,
    extrinsics: &Mounting,
    reference_ns: u64,
    out: &mut Vec<DVec3>,
    second_half: &mut Vec<DVec3>,
) -> DeskewStats {
    let chain = DeskewChain::new(scan, motion, extrinsics, reference_ns);
    let points = scan.points();
    let (head, tail) = points.split_at(points.len() / 2);
    out.clear();
    out.reserve(points.len());
    second_half.clear();
    let (first, second) = rayon::join(
        || chain.points_into(head, out),
        || chain.points_into(tail, second_half),
    );
    out.extend_from_slice(second_half);
    DeskewStats {
        written: out.len(),
        skipped_nonfinite: first.skipped_nonfinite + second.skipped_nonfinite,
        extrapolated: first.extrapolated + second.extrapolated,
        reference_extrapolated: chain.reference_extrapolated,
    }
}

/// Everything a scan's points share on their way to the body frame at the reference.
struct DeskewChain<'a> {
    motion: &'a BodyMotion,
    extrinsics: &'a Mounting,
    start_time_ns: u64,
    /// T_WB(ref)^-1 as a rotation and the body origin at ref, so that large world
    /// coordinates cancel before they are rotated.
    reference: Option<(DQuat, DVec3)>,
    reference_extrapolated: bool,
    knots: Option<Knots>,
    rotor_from_lidar: Affine,
}

impl<'a> DeskewChain<'a> {
    fn new(
        scan: &LidarScan,
        motion: &'a BodyMotion,
        extrinsics: &'a Mounting,
        reference_ns: u64,
    ) -> Self {
        let reference = motion.pose_at_cached(reference_ns, &mut SegmentCache::default());
        let reference_extrapolated = reference.is_none_or(|(_, e)| e);
        let reference = reference.map(|(p, _)| (p.rotation.inverse(), p.translation));
        let knots = reference.and_then(|reference| {
            Knots::new(
                motion,
                reference,
                extrinsics,
                scan.start_time_ns,
                scan.end_time_ns,
            )
        });
        Self {
            motion,
            extrinsics,
            start_time_ns: scan.start_time_ns,
            reference,
            reference_extrapolated,
            knots,
            rotor_from_lidar: Affine::from(extrinsics.rotor_from_lidar),
        }
    }

    /// Appends the valid ones of `points` to `out`; `written` is what was appended.
    fn points_into(&self, points: &[ScanPoint], out: &mut Vec<DVec3>) -> DeskewStats {
        let mut stats = DeskewStats::default();
        let mut cache = SegmentCache::default();
        let mut cursor = 0;
        let before = out.len();
        for point in points {
            let p_lidar = DVec3::new(point.x as f64, point.y as f64, point.z as f64);
            let theta = point.rotor_angle as f64;
            if !p_lidar.is_finite() || !theta.is_finite() {
                stats.skipped_nonfinite += 1;
                continue;
            }
            // motor base <- rotor(theta) <- LiDAR, the rotor turn about z by hand.
            let p_rotor = self.rotor_from_lidar.apply(p_lidar);
            let (sin, cos) = sin_cos(theta);
            let p_motor_base = DVec3::new(
                cos * p_rotor.x - sin * p_rotor.y,
                sin * p_rotor.x + cos * p_rotor.y,
                p_rotor.z,
            );
            let t_j = self.start_time_ns.saturating_add(point.offset_ns as u64);
            let fast = self
                .knots
                .as_ref()
                .and_then(|k| k.apply(t_j, p_motor_base, &mut cursor));
            let (p_body_ref, extrapolated) = match fast {
                Some(p) => (p, self.motion.is_outside(t_j)),
                None => exact_point(
                    self.motion,
                    self.reference,
                    self.extrinsics,
                    t_j,
                    p_motor_base,
                    &mut cache,
                ),
            };
            if !p_body_ref.is_finite() {
                stats.skipped_nonfinite += 1;
                continue;
            }
            stats.extrapolated += extrapolated as usize;
            out.push(p_body_ref);
        }
        stats.written = out.len() - before;
        stats
    }
}

/// One point in the motor base at time `t_j` to the body at the reference, with the pose
/// interpolated exactly (for points outside the scan's knots), and whether it was
/// extrapolated.
fn exact_point(
    motion: &BodyMotion,
    reference: Option<(DQuat, DVec3)>,
    extrinsics: &Mounting,
    t_j: u64,
    p_motor_base: DVec3,
    cache: &mut SegmentCache,
) -> (DVec3, bool) {
    let p_body_t = extrinsics
        .body_from_motor_base
        .transform_point(p_motor_base);
    match (reference, motion.pose_at_cached(t_j, cache)) {
        (Some((ref_from_world_rotation, world_origin_ref)), Some((world_from_body_t, e))) => {
            // T_WB(ref)^-1 * T_WB(t) * p = R_ref^-1 (R_t p + r_t - r_ref).
            let offset = world_from_body_t.rotation * p_body_t
                + (world_from_body_t.translation - world_origin_ref);
            (ref_from_world_rotation * offset, e)
        }
        _ => (p_body_t, true),
    }
}

/// `p -> linear * p + offset`.
#[derive(Debug, Clone, Copy)]
struct Affine {
    linear: DMat3,
    offset: DVec3,
}

impl From<RigidTransform> for Affine {
    fn from(iso: RigidTransform) -> Self {
        Self {
            linear: DMat3::from_quat(iso.rotation),
            offset: iso.translation,
        }
    }
}

impl Affine {
    const ZERO: Affine = Affine {
        linear: DMat3::ZERO,
        offset: DVec3::ZERO,
    };

    #[inline]
    fn apply(&self, p: DVec3) -> DVec3 {
        self.linear * p + self.offset
    }
}

/// Evenly spaced knots per scan of [`Knots`]: over a 0.1 s scan, 0.4 ms apart, where the
/// chord of a 3 rad/s turn is 2e-7 rad off the arc.
const EVEN_KNOTS: usize = 256;

/// Knots at most: the even ones, the end, and every motion sample, where the angular
/// velocity jumps.
const KNOTS: usize = EVEN_KNOTS + 2 + BODY_MOTION_CAPACITY;

/// The time-varying part of the chain, ref <- body(t) <- motor base, as affine maps at
/// knot times over the scan, with their change per ns to the next knot: between knots the
/// map is interpolated linearly, which costs a fraction of a slerp per point.
struct Knots {
    len: usize,
    times: [u64; KNOTS],
    at: [(Affine, Affine); KNOTS],
}

impl Knots {
    fn new(
        motion: &BodyMotion,
        (ref_from_world_rotation, world_origin_ref): (DQuat, DVec3),
        extrinsics: &Mounting,
        start_ns: u64,
        end_ns: u64,
    ) -> Option<Self> {
        if end_ns <= start_ns || motion.is_empty() {
            return None;
        }
        let mut times = [0u64; KNOTS];
        let mut len = 0;
        let even = (0..=EVEN_KNOTS)
            .map(|k| start_ns + ((end_ns - start_ns) as f64 * k as f64 / EVEN_KNOTS as f64) as u64);
        let mut samples = motion.times[..motion.len]
            .iter()
            .copied()
            .filter(|&t| t > start_ns && t < end_ns)
            .peekable();
        for t in even.chain(std::iter::once(end_ns)) {
            while let Some(sample) = samples.next_if(|&sample| sample < t) {
                times[len] = sample;
                len += 1;
            }
            if len == 0 || times[len - 1] < t.min(end_ns) {
                times[len] = t.min(end_ns);
                len += 1;
            }
        }
        let mut cache = SegmentCache::default();
        let mut at = [(Affine::ZERO, Affine::ZERO); KNOTS];
        for (k, &t) in times[..len].iter().enumerate() {
            let (world_from_body, _) = motion.pose_at_cached(t, &mut cache)?;
            let ref_from_body = RigidTransform::new(
                ref_from_world_rotation * world_from_body.rotation,
                ref_from_world_rotation * (world_from_body.translation - world_origin_ref),
            );
            at[k].0 = Affine::from(ref_from_body.compose(&extrinsics.body_from_motor_base));
        }
        for k in 0..len - 1 {
            let per_ns = 1.0 / (times[k + 1] - times[k]) as f64;
            at[k].1 = Affine {
                linear: (at[k + 1].0.linear - at[k].0.linear) * per_ns,
                offset: (at[k + 1].0.offset - at[k].0.offset) * per_ns,
            };
        }
        Some(Self { len, times, at })
    }

    /// The point in the body at the reference, or None outside the knots. `cursor` is the
    /// knot last used: points come in time order.
    #[inline]
    fn apply(&self, t_ns: u64, p_motor_base: DVec3, cursor: &mut usize) -> Option<DVec3> {
        let times = &self.times[..self.len];
        if t_ns < times[0] || t_ns > times[self.len - 1] {
            return None;
        }
        let mut k = *cursor;
        if t_ns < times[k] {
            k = times.partition_point(|&t| t <= t_ns) - 1;
        }
        while k + 2 < self.len && t_ns >= times[k + 1] {
            k += 1;
        }
        *cursor = k;
        let (this, change) = &self.at[k];
        let dt = (t_ns - times[k]) as f64;
        Some(this.apply(p_motor_base) + (change.linear * p_motor_base + change.offset) * dt)
    }
}

/// `theta.sin_cos()` without the libm call: a quarter-turn reduction and Taylor series on
/// [-pi/4, pi/4] (about 1e-15 off).
#[inline]
fn sin_cos(theta: f64) -> (f64, f64) {
    if !(theta.abs() < 1e6) {
        return theta.sin_cos();
    }
    const PIO2_HI: f64 = 1.570_796_326_734_125_6;
    const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
    let quadrant = crate::odometry::floor_i64(theta * std::f64::consts::FRAC_2_PI + 0.5);
    let q = quadrant as f64;
    let r = (theta - q * PIO2_HI) - q * PIO2_LO;
    let r2 = r * r;
    let sin = r + r
        * r2
        * (-1.0 / 6.0
            + r2 * (1.0 / 120.0
                + r2 * (-1.0 / 5040.0
                    + r2 * (1.0 / 362_880.0
                        + r2 * (-1.0 / 39_916_800.0
                            + r2 * (1.0 / 6_227_020_800.0 + r2 * (-1.0 / 1_307_674_368_000.0)))))));
    let cos = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0
                + r2 * (-1.0 / 720.0
                    + r2 * (1.0 / 40_320.0
                        + r2 * (-1.0 / 3_628_800.0
                            + r2 * (1.0 / 479_001_600.0 + r2 * (-1.0 / 87_178_291_200.0)))))));
    match quadrant & 3 {
        0 => (sin, cos),
        1 => (cos, -sin),
        2 => (-sin, -cos),
        _ => (-cos, sin),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeos_types::ScanPoint;
    use std::f64::consts::{PI, TAU};

    fn empty_scan() -> Box<LidarScan> {
        bytemuck::zeroed_box()
    }

    fn push_point(scan: &mut LidarScan, p: DVec3, offset_ns: u32, rotor_angle: f64) {
        let i = scan.len as usize;
        scan.points[i] = ScanPoint {
            x: p.x as f32,
            y: p.y as f32,
            z: p.z as f32,
            intensity: 0.0,
            offset_ns,
            rotor_angle: rotor_angle.rem_euclid(TAU) as f32,
        };
        scan.len += 1;
    }

    fn stored(scan: &LidarScan, i: usize) -> DVec3 {
        let p = scan.points[i];
        DVec3::new(p.x as f64, p.y as f64, p.z as f64)
    }

    fn some_pose(k: f64) -> RigidTransform {
        RigidTransform::new(
            DQuat::from_euler(glam::EulerRot::ZYX, 0.3 + 0.2 * k, 0.05 * k, -0.04),
            DVec3::new(10.0 + 3.0 * k, -4.0 + 0.5 * k, 2.0 - 0.1 * k),
        )
    }

    #[test]
    fn static_body_and_rotor_give_the_extrinsics_alone() {
        let extrinsics = aeos_types::SensorModel::mid360_tilted().mounting;
        let mut motion = BodyMotion::new();
        motion.push(1_000_000_000, some_pose(0.0)).unwrap();
        motion.push(1_100_000_000, some_pose(0.0)).unwrap();
        let mut scan = empty_scan();
        scan.start_time_ns = 1_000_000_000;
        scan.end_time_ns = 1_100_000_000;
        let theta = 1.234_f32 as f64;
        for i in 0..1000u32 {
            let a = i as f64 * 0.37;
            let p = DVec3::new(5.0 * a.cos(), 5.0 * a.sin(), 0.3 * (a * 3.0).sin());
            push_point(&mut scan, p, i * 100_000, theta);
        }
        let mut out = Vec::new();
        let stats = deskew(&scan, &motion, &extrinsics, scan.end_time_ns, &mut out);
        assert_eq!(
            stats,
            DeskewStats {
                written: 1000,
                skipped_nonfinite: 0,
                extrapolated: 0,
                reference_extrapolated: false
            }
        );
        let body_from_lidar = extrinsics.body_from_lidar(theta);
        for (i, p) in out.iter().enumerate() {
            let expected = body_from_lidar.transform_point(stored(&scan, i));
            assert!((*p - expected).length() < 1e-12, "{i}: {p} vs {expected}");
        }
    }

    #[test]
    fn a_pure_rotor_turn_is_undone() {
        // A still body facing the wall x = 3 m (body frame); the rotor turns 1.5 turns during
        // the scan, so the LiDAR sees the wall only at some angles, each time from another
        // sensor orientation.
        let extrinsics = aeos_types::SensorModel::mid360_tilted().mounting;
        let mut motion = BodyMotion::new();
        let pose = some_pose(1.0);
        motion.push(0, pose).unwrap();
        motion.push(100_000_000, pose).unwrap();
        let mut scan = empty_scan();
        scan.end_time_ns = 100_000_000;
        let wall_x = 3.0;
        let (mut hits, mut spread) = (0, f64::NEG_INFINITY);
        for i in 0..4000u32 {
            let offset_ns = i * 25_000;
            let theta = 1.5 * TAU * offset_ns as f64 * 1e-8;
            let az = i as f64 * 2.399;
            let el = 0.8 * ((i as f64) * 0.7).sin();
            let d_lidar = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let body_from_lidar = extrinsics.body_from_lidar(theta);
            let origin = body_from_lidar.translation;
            let d_body = body_from_lidar.transform_vector(d_lidar);
            if d_body.x < 0.2 {
                continue;
            }
            let range = (wall_x - origin.x) / d_body.x;
            let p_body = origin + d_body * range;
            let p_lidar = body_from_lidar.inverse().transform_point(p_body);
            push_point(&mut scan, p_lidar, offset_ns, theta);
            // Ignoring the rotor turn (one angle for all) would put the point elsewhere.
            let wrong = extrinsics.body_from_lidar(0.0).transform_point(p_lidar);
            spread = spread.max((wrong.x - wall_x).abs());
            hits += 1;
        }
        assert!(hits > 500, "{hits}");
        assert!(spread > 1.0, "the test must exercise the rotor: {spread}");
        let mut out = Vec::new();
        let stats = deskew(&scan, &motion, &extrinsics, scan.end_time_ns, &mut out);
        assert_eq!(stats.written, hits);
        let worst = out.iter().map(|p| (p.x - wall_x).abs()).fold(0.0, f64::max);
        // f32 storage of the point (~1e-6 m at metres) and of the angle (~4e-7 rad).
        assert!(worst < 2e-5, "worst distance from the wall {worst}");
    }

    #[test]
    fn interpolation_is_exact_at_the_samples_and_slerps_between() {
        let mut motion = BodyMotion::new();
        let times = [1_000u64, 5_001_000, 10_001_000, 15_001_000];
        for (k, &t) in times.iter().enumerate() {
            motion.push(t, some_pose(k as f64)).unwrap();
        }
        for (k, &t) in times.iter().enumerate() {
            assert_eq!(motion.pose_at(t), Some(some_pose(k as f64)));
        }
        // Half way: translation midpoint, rotation half the relative turn.
        let (a, b) = (some_pose(1.0), some_pose(2.0));
        let mid = motion.pose_at(7_501_000).unwrap();
        assert!((mid.translation - (a.translation + b.translation) * 0.5).length() < 1e-12);
        let half = (a.rotation.inverse() * mid.rotation).angle_between(DQuat::IDENTITY);
        let full = (a.rotation.inverse() * b.rotation).angle_between(DQuat::IDENTITY);
        assert!((half - full / 2.0).abs() < 1e-12, "{half} {full}");
        assert!((mid.rotation.angle_between(b.rotation) - full / 2.0).abs() < 1e-12);
        // Approaching a sample from either side is continuous.
        let near = motion.pose_at(10_000_999).unwrap();
        assert!((near.translation - b.translation).length() < 1e-6);
        assert!(near.rotation.angle_between(b.rotation) < 1e-6);
        assert!(!motion.is_outside(7_501_000));
        assert!(motion.is_outside(0) && motion.is_outside(15_001_001));
    }

    #[test]
    fn outside_the_samples_the_nearest_interval_is_continued() {
        let mut motion = BodyMotion::new();
        let w = 2.0; // rad/s about z, 1 m/s along x
        for k in 0..3u64 {
            let t = k as f64 * 0.005;
            let pose = RigidTransform::new(DQuat::from_rotation_z(w * t), DVec3::new(t, 0.0, 0.0));
            motion.push(k * 5_000_000, pose).unwrap();
        }
        for t_ns in [20_000_000u64, 50_000_000] {
            let t = t_ns as f64 * 1e-9;
            let pose = motion.pose_at(t_ns).unwrap();
            assert!((pose.translation - DVec3::new(t, 0.0, 0.0)).length() < 1e-12);
            assert!(pose.rotation.angle_between(DQuat::from_rotation_z(w * t)) < 1e-9);
        }
        let mut single = BodyMotion::new();
        single.push(7, some_pose(0.0)).unwrap();
        assert_eq!(single.pose_at(0), Some(some_pose(0.0)));
        assert_eq!(single.pose_at(1_000), Some(some_pose(0.0)));
        assert_eq!(BodyMotion::new().pose_at(0), None);
    }

    #[test]
    fn extrapolated_and_nonfinite_points_are_counted_not_lost() {
        let extrinsics = aeos_types::SensorModel::mid360_tilted().mounting;
        let mut motion = BodyMotion::new();
        motion.push(10_000_000, some_pose(0.0)).unwrap();
        motion.push(20_000_000, some_pose(0.1)).unwrap();
        let mut scan = empty_scan();
        scan.start_time_ns = 5_000_000;
        for i in 0..10u32 {
            push_point(&mut scan, DVec3::new(3.0, 1.0, 0.5), i * 2_000_000, 0.5);
        }
        scan.points[3].x = f32::NAN;
        scan.points[6].rotor_angle = f32::INFINITY;
        let mut out = Vec::with_capacity(4);
        let stats = deskew(&scan, &motion, &extrinsics, 20_000_000, &mut out);
        // Times 5..23 ms: 5, 7, 9 before and 21, 23 after the samples; 3 and 6 are skipped.
        assert_eq!(
            stats,
            DeskewStats {
                written: 8,
                skipped_nonfinite: 2,
                extrapolated: 5,
                reference_extrapolated: false
            }
        );
        assert_eq!(out.len(), 8);
        assert!(out.iter().all(|p| p.is_finite()));
        // The capacity is reused.
        let capacity = out.capacity();
        let ptr = out.as_ptr();
        deskew(&scan, &motion, &extrinsics, 30_000_000, &mut out);
        assert_eq!((out.capacity(), out.as_ptr()), (capacity, ptr));
        // With no motion at all the body is taken to be still.
        let stats = deskew(&scan, &BodyMotion::new(), &extrinsics, 0, &mut out);
        assert_eq!((stats.written, stats.extrapolated), (8, 8));
        assert!(stats.reference_extrapolated);
        let expected = extrinsics
            .body_from_lidar(0.5f32 as f64)
            .transform_point(stored(&scan, 0));
        assert!((out[0] - expected).length() < 1e-12);
    }

    #[test]
    fn push_rejects_bad_samples() {
        let mut motion = BodyMotion::new();
        motion.push(10, RigidTransform::IDENTITY).unwrap();
        assert!(matches!(
            motion.push(10, RigidTransform::IDENTITY),
            Err(BodyMotionError::NotIncreasing { .. })
        ));
        let nan = RigidTransform::new(DQuat::IDENTITY, DVec3::new(f64::NAN, 0.0, 0.0));
        assert!(matches!(
            motion.push(11, nan),
            Err(BodyMotionError::NonFinite { .. })
        ));
        let long = RigidTransform::new(DQuat::from_xyzw(0.0, 0.0, 0.0, 2.0), DVec3::ZERO);
        assert!(matches!(
            motion.push(12, long),
            Err(BodyMotionError::NotUnit { .. })
        ));
        for k in 1..BODY_MOTION_CAPACITY as u64 {
            motion.push(10 + k, RigidTransform::IDENTITY).unwrap();
        }
        assert_eq!(
            motion.push(1_000, RigidTransform::IDENTITY),
            Err(BodyMotionError::Full)
        );
        motion.clear();
        assert!(motion.is_empty());
        motion.push(0, RigidTransform::IDENTITY).unwrap();
        assert_eq!(motion.len(), 1);
    }

    #[test]
    fn sin_cos_matches_libm() {
        for i in -20_000..20_000 {
            let theta = i as f64 * 0.000_731 * PI;
            let (s, c) = sin_cos(theta);
            let (s_ref, c_ref) = theta.sin_cos();
            assert!(
                (s - s_ref).abs() < 1e-14 && (c - c_ref).abs() < 1e-14,
                "{theta}"
            );
        }
        assert_eq!(sin_cos(1e7), 1e7f64.sin_cos());
    }

    #[test]
    fn knots_match_the_exact_motion_of_a_fast_turn() {
        // 3 to 5 rad/s yaw and 2 m/s over a scan whose IMU samples are 5 ms apart.
        let extrinsics = aeos_types::SensorModel::mid360_tilted().mounting;
        let mut motion = BodyMotion::new();
        for k in 0..=20u64 {
            let t = k as f64 * 0.005;
            let yaw = 3.0 * t + 0.05 * (40.0 * t).sin();
            let pose = RigidTransform::new(
                DQuat::from_euler(glam::EulerRot::ZYX, yaw, 0.1 * t, 0.0),
                DVec3::new(100.0 + 2.0 * t, -50.0, 3.0),
            );
            motion.push(k * 5_000_000, pose).unwrap();
        }
        let mut scan = empty_scan();
        scan.end_time_ns = 100_000_000;
        for i in 0..5000u32 {
            let a = i as f64 * 0.37;
            let p = DVec3::new(80.0 * a.cos(), 80.0 * a.sin(), 10.0 * (a * 3.0).sin());
            push_point(&mut scan, p, i * 20_000, a);
        }
        let mut out = Vec::new();
        deskew(&scan, &motion, &extrinsics, scan.end_time_ns, &mut out);
        let reference = motion.pose_at(scan.end_time_ns).unwrap().inverse();
        for (i, p) in out.iter().enumerate() {
            let point = scan.points[i];
            let t = point.offset_ns as u64;
            let expected = reference
                .compose(&motion.pose_at(t).unwrap())
                .compose(&extrinsics.body_from_lidar(point.rotor_angle as f64))
                .transform_point(stored(&scan, i));
            assert!((*p - expected).length() < 1e-4, "{i}: {p} vs {expected}");
        }
    }

    #[test]
    fn the_extrinsics_turn_about_body_z() {
        let e = aeos_types::SensorModel::mid360_tilted().mounting;
        let at_90 = e.body_from_lidar(PI / 2.0).transform_vector(DVec3::X);
        assert!((at_90 - DVec3::Y).length() < 1e-12);
        let side = e.body_from_lidar(0.0).transform_vector(DVec3::Y);
        assert!((side.z - 0.5).abs() < 1e-12);
    }

    #[test]
    fn deskew_in_two_equals_deskew_bit_for_bit() {
        let extrinsics = aeos_types::SensorModel::mid360_tilted().mounting;
        let mut motion = BodyMotion::new();
        for k in 0..5u64 {
            // Samples cover only part of the scan: the rest is extrapolated.
            motion
                .push(20_000_000 + k * 15_000_000, some_pose(k as f64 * 0.1))
                .unwrap();
        }
        let mut scan = empty_scan();
        scan.end_time_ns = 100_000_000;
        for i in 0..5001u32 {
            let a = i as f64 * 0.731;
            let p = if i % 613 == 0 {
                DVec3::new(f64::NAN, 1.0, 1.0)
            } else {
                DVec3::new(4.0 * a.cos(), 4.0 * a.sin(), (a * 0.3).sin())
            };
            push_point(&mut scan, p, i * 19_990, a * 0.01);
        }
        let mut one = Vec::new();
        let (mut two, mut second_half) = (Vec::new(), Vec::new());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("two threads");
        let serial = deskew(&scan, &motion, &extrinsics, scan.end_time_ns, &mut one);
        let parallel = pool.install(|| {
            deskew_in_two(
                &scan,
                &motion,
                &extrinsics,
                scan.end_time_ns,
                &mut two,
                &mut second_half,
            )
        });
        assert_eq!(serial, parallel);
        assert!(
            serial.extrapolated > 0 && serial.skipped_nonfinite == 9,
            "{serial:?}"
        );
        let bits = |v: &[DVec3]| -> Vec<[u64; 3]> {
            v.iter()
                .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
                .collect()
        };
        assert_eq!(bits(&one), bits(&two));
    }
}
