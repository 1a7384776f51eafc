//! The LIO core: IMU propagation between scans, deskew, the iterated update against the
//! voxel map, and the map's growth. Plain type, no I/O; the process and the offline runner
//! call the same code.

use std::collections::VecDeque;

use aeos_types::{Imu, LidarScan, Mounting, RigidTransform, SensorModel};
use glam::{DQuat, DVec3};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::deskew::{deskew_in_two, BodyMotion};
use crate::propagation::{Covariance, ImuNoiseDensity, NavState, PropagationError, Propagator};
use crate::update::{iterated_update, UpdateConfig, UpdateError, UpdateReport, UpdateScratch};
use crate::voxel_map::{VoxelMap, VoxelMapConfig};

/// Settings of the odometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LioConfig {
    /// The sensor's mounting on the rotor (from its [`SensorModel`]).
    pub mounting: Mounting,
    pub map: VoxelMapConfig,
    pub update: UpdateConfig,
    pub imu_noise: ImuNoiseDensity,
    /// IMU samples farther apart are not integrated across (default 50 ms).
    pub max_imu_gap_ns: u64,
    /// Scan points are thinned to one per voxel of this size before the update (default 0.3 m).
    pub scan_voxel_m: f64,
    /// Map voxels farther than this from the body are dropped (default 100 m).
    pub map_radius_m: f64,
    /// IMU samples averaged to find gravity before the first scan (default 10, body at rest).
    pub init_imu_samples: usize,
}

impl Default for LioConfig {
    fn default() -> Self {
        Self {
            mounting: SensorModel::mid360_tilted().mounting,
            map: VoxelMapConfig::default(),
            update: UpdateConfig::default(),
            imu_noise: ImuNoiseDensity::default(),
            max_imu_gap_ns: 50_000_000,
            scan_voxel_m: 0.3,
            map_radius_m: 100.0,
            init_imu_samples: 10,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LioError {
    #[error(transparent)]
    Imu(#[from] PropagationError),
    #[error("scan {seq}: {source}")]
    Update {
        seq: u64,
        #[source]
        source: UpdateError,
    },
    #[error(
        "scan {seq} ends at {end_ns} ns, before the state at {state_ns} ns: out of order, skipped"
    )]
    ScanOutOfOrder {
        seq: u64,
        end_ns: u64,
        state_ns: u64,
    },
    #[error("scan {seq}: no IMU yet to start from; skipped")]
    NotInitialised { seq: u64 },
    #[error("scan {seq} has no valid points; skipped")]
    EmptyScan { seq: u64 },
}

/// The estimate after a scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LioEstimate {
    pub time_ns: u64,
    pub state: NavState,
    pub covariance: Covariance,
    /// None for the first scan, which only builds the map.
    pub update: Option<UpdateReport>,
    pub points_used: usize,
}

/// IMU samples held at most (2 s at 200 Hz).
const IMU_QUEUE: usize = 400;

/// LiDAR-inertial odometry for a LiDAR on a rotor.
pub struct Lio {
    config: LioConfig,
    propagator: Option<Propagator>,
    gravity_samples: Vec<Vector3<f64>>,
    /// IMU samples newer than the state, waiting for the scan that ends after them.
    imu_queue: VecDeque<Imu>,
    motion: BodyMotion,
    map: VoxelMap,
    scratch: UpdateScratch,
    deskewed: Vec<DVec3>,
    /// The second half of the scan, deskewed on the other thread.
    deskewed_tail: Vec<DVec3>,
    thinned: Vec<DVec3>,
    /// The thinning of each half of the deskewed scan.
    thinning: [Thinning; 2],
    world: Vec<DVec3>,
    /// The pose of the last estimate while its scan has yet to be added to the map.
    map_pending: Option<RigidTransform>,
    /// Where far voxels were last dropped.
    pruned_at: Option<DVec3>,
    /// IMU samples that could not be integrated (gaps, NaN, out of order), all logged.
    imu_errors: u64,
}

impl Lio {
    pub fn new(config: LioConfig) -> Self {
        Self {
            map: VoxelMap::new(config.map),
            config,
            propagator: None,
            gravity_samples: Vec::with_capacity(config.init_imu_samples),
            imu_queue: VecDeque::with_capacity(IMU_QUEUE),
            motion: BodyMotion::new(),
            scratch: UpdateScratch::default(),
            deskewed: Vec::with_capacity(aeos_types::SCAN_MAX_POINTS),
            deskewed_tail: Vec::with_capacity(aeos_types::SCAN_MAX_POINTS),
            thinned: Vec::with_capacity(aeos_types::SCAN_MAX_POINTS),
            // thin_in_two gives each half at most half the scan (rounded up).
            thinning: [
                Thinning::with_capacity(aeos_types::SCAN_MAX_POINTS.div_ceil(2)),
                Thinning::with_capacity(aeos_types::SCAN_MAX_POINTS.div_ceil(2)),
            ],
            world: Vec::with_capacity(aeos_types::SCAN_MAX_POINTS),
            map_pending: None,
            pruned_at: None,
            imu_errors: 0,
        }
    }

    pub fn map(&self) -> &VoxelMap {
        &self.map
    }

    /// IMU samples that could not be integrated so far (each is logged as a warning).
    pub fn imu_errors(&self) -> u64 {
        self.imu_errors
    }

    /// The last processed scan, deskewed, in the world frame at its estimated pose.
    pub fn registered_points(&self) -> impl Iterator<Item = DVec3> + '_ {
        let pose = self
            .propagator
            .as_ref()
            .map_or(RigidTransform::IDENTITY, |p| iso(&p.state));
        self.deskewed.iter().map(move |p| pose.transform_point(*p))
    }

    /// Feeds one IMU sample. Before the first scan the first samples find gravity (the
    /// body must be at rest); after that samples wait until a scan ends after them, so that
    /// the state is propagated exactly to each scan's end.
    pub fn push_imu(&mut self, imu: &Imu) -> Result<(), LioError> {
        if self.propagator.is_none() {
            let accel = Vector3::from(imu.accel);
            if accel.iter().all(|v| v.is_finite()) {
                self.gravity_samples.push(accel);
            }
            if self.gravity_samples.len() >= self.config.init_imu_samples.max(1) {
                self.start(imu);
            }
            return Ok(());
        }
        if self.imu_queue.len() == IMU_QUEUE {
            // Scans stopped coming: keep propagating with the oldest sample.
            if let Some(oldest) = self.imu_queue.pop_front() {
                self.propagate(&oldest)?;
            }
        }
        self.imu_queue.push_back(*imu);
        Ok(())
    }

    fn propagate(&mut self, imu: &Imu) -> Result<(), LioError> {
        let Some(p) = &mut self.propagator else {
            return Ok(());
        };
        p.propagate(imu)?;
        let pose = iso(&p.state);
        if self.motion.push(p.time_ns(), pose).is_err() {
            self.motion.clear();
            let _ = self.motion.push(p.time_ns(), pose);
        }
        Ok(())
    }

    /// At rest the accelerometer reads -g in the body frame: level the state with it.
    fn start(&mut self, imu: &Imu) {
        let mean =
            self.gravity_samples.iter().sum::<Vector3<f64>>() / self.gravity_samples.len() as f64;
        let level = UnitQuaternion::rotation_between(&mean, &Vector3::z())
            .unwrap_or_else(UnitQuaternion::identity);
        let state = NavState {
            rotation: level,
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
        };
        let mut propagator = Propagator::new(
            state,
            initial_covariance(),
            imu.time_ns,
            self.config.imu_noise,
            self.config.max_imu_gap_ns,
        );
        let _ = propagator.propagate(imu);
        self.motion.clear();
        let _ = self.motion.push(imu.time_ns, iso(&propagator.state));
        self.propagator = Some(propagator);
    }

    /// Starts the filter at a known state instead of levelling it at rest: the truth where a
    /// flight is joined midway. Biases start at zero with the usual initial covariance; the
    /// IMU samples after `time_ns` propagate from here.
    pub fn start_at(&mut self, time_ns: u64, world_from_body: RigidTransform, velocity: DVec3) {
        let q = world_from_body.rotation;
        let t = world_from_body.translation;
        let state = NavState {
            rotation: nav_rotation(q),
            position: Vector3::new(t.x, t.y, t.z),
            velocity: Vector3::new(velocity.x, velocity.y, velocity.z),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
        };
        let propagator = Propagator::new(
            state,
            initial_covariance(),
            time_ns,
            self.config.imu_noise,
            self.config.max_imu_gap_ns,
        );
        self.imu_queue.clear();
        self.motion.clear();
        let _ = self.motion.push(time_ns, iso(&propagator.state));
        self.propagator = Some(propagator);
    }

    /// Deskews the scan with the propagated motion, refines the state at the scan's end
    /// against the map, and adds the scan to the map.
    pub fn process_scan(&mut self, scan: &LidarScan) -> Result<LioEstimate, LioError> {
        let estimate = self.estimate_scan(scan)?;
        self.add_scan_to_map();
        Ok(estimate)
    }

    /// The first half of [`Lio::process_scan`]: the estimate at the scan's end, without
    /// adding the scan to the map. A process publishes the estimate before it calls
    /// [`Lio::add_scan_to_map`], which keeps the map's growth out of the latency; the
    /// next scan adds the map's share first if it was not called.
    pub fn estimate_scan(&mut self, scan: &LidarScan) -> Result<LioEstimate, LioError> {
        self.add_scan_to_map();
        let seq = scan.trace.seq;
        let end = scan.end_time_ns;
        let mut imu_error = None;
        while self.imu_queue.front().is_some_and(|imu| imu.time_ns <= end) {
            if let Some(imu) = self.imu_queue.pop_front() {
                if let Err(e) = self.propagate(&imu) {
                    self.imu_errors += 1;
                    imu_error.get_or_insert(e);
                }
            }
        }
        if let Some(e) = imu_error {
            tracing::warn!("scan {seq}: {e}");
        }
        let Some(propagator) = &mut self.propagator else {
            return Err(LioError::NotInitialised { seq });
        };
        if end < propagator.time_ns() {
            return Err(LioError::ScanOutOfOrder {
                seq,
                end_ns: end,
                state_ns: propagator.time_ns(),
            });
        }
        propagator.predict_to(end);
        let _ = self.motion.push(end, iso(&propagator.state));
        let stats = deskew_in_two(
            scan,
            &self.motion,
            &self.config.mounting,
            end,
            &mut self.deskewed,
            &mut self.deskewed_tail,
        );
        if stats.written == 0 {
            return Err(LioError::EmptyScan { seq });
        }
        thin_in_two(
            &self.deskewed,
            self.config.scan_voxel_m,
            &mut self.thinning,
            &mut self.thinned,
        );
        let first = self.map.point_count() == 0;
        let update = if first {
            None
        } else {
            let report = iterated_update(
                &mut propagator.state,
                &mut propagator.covariance,
                &self.thinned,
                &self.map,
                &self.config.update,
                &mut self.scratch,
            )
            .map_err(|source| LioError::Update { seq, source })?;
            Some(report)
        };
        let pose = iso(&propagator.state);
        self.map_pending = Some(pose);
        self.motion.clear();
        let _ = self.motion.push(end, pose);
        Ok(LioEstimate {
            time_ns: end,
            state: propagator.state,
            covariance: propagator.covariance,
            update,
            points_used: self.thinned.len(),
        })
    }

    /// Adds the last estimated scan, thinned, to the map at its estimated pose (once).
    pub fn add_scan_to_map(&mut self) {
        let Some(pose) = self.map_pending.take() else {
            return;
        };
        self.world.clear();
        self.world
            .extend(self.thinned.iter().map(|p| pose.transform_point(*p)));
        self.map.insert(&self.world);
        // Dropping far voxels walks the whole map: do it once per tenth of the radius flown.
        let moved = self
            .pruned_at
            .map_or(f64::INFINITY, |at| at.distance(pose.translation));
        if moved > 0.1 * self.config.map_radius_m {
            self.map
                .remove_far(pose.translation, self.config.map_radius_m);
            self.pruned_at = Some(pose.translation);
        }
    }
}

/// One point per voxel (the first), into `out`, in Morton order of the voxels: the map
/// search then meets the voxels it just loaded, and its cost is mostly cache misses. Each
/// half of the points is thinned on its own rayon thread and the two are merged; where
/// both halves have a voxel the first half's point is the first, so the result is the
/// same as one pass over all points.
fn thin_in_two(points: &[DVec3], voxel: f64, halves: &mut [Thinning; 2], out: &mut Vec<DVec3>) {
    let (head, tail) = points.split_at(points.len() / 2);
    let [first, second] = halves;
    rayon::join(|| first.thin(head, voxel), || second.thin(tail, voxel));
    out.clear();
    let (mut a, mut b) = (
        first.keyed.iter().peekable(),
        second.keyed.iter().peekable(),
    );
    loop {
        let next = match (a.peek(), b.peek()) {
            (Some(x), Some(y)) if x.0 == y.0 => {
                b.next();
                a.next()
            }
            (Some(x), Some(y)) if x.0 < y.0 => a.next(),
            (Some(_), Some(_)) | (None, Some(_)) => b.next(),
            (Some(_), None) => a.next(),
            (None, None) => break,
        };
        if let Some((_, p)) = next {
            out.push(*p);
        }
    }
}

/// One half of a scan's thinning: its voxels' first points, sorted by Morton key.
struct Thinning {
    occupied: CellSet,
    keyed: Vec<(u64, DVec3)>,
}

impl Thinning {
    fn with_capacity(points: usize) -> Self {
        Self {
            occupied: CellSet::with_capacity(points),
            keyed: Vec::with_capacity(points),
        }
    }

    fn thin(&mut self, points: &[DVec3], voxel: f64) {
        self.occupied.clear();
        self.keyed.clear();
        let inv = 1.0 / voxel;
        for p in points {
            let key = morton_key((
                floor_i64(p.x * inv),
                floor_i64(p.y * inv),
                floor_i64(p.z * inv),
            ));
            if self.occupied.insert(key) {
                self.keyed.push((key, *p));
            }
        }
        self.keyed.sort_unstable_by_key(|(key, _)| *key);
    }
}

/// A set of Morton keys for one scan's voxels: open addressing in a table twice the
/// scan's size (it stays in cache), cleared per scan by emptying the slots it filled.
struct CellSet {
    slots: Vec<u64>,
    shift: u32,
    filled: Vec<u32>,
}

impl CellSet {
    /// No Morton key is all ones (it has 63 bits).
    const EMPTY: u64 = u64::MAX;

    fn with_capacity(keys: usize) -> Self {
        let slots = (2 * keys).next_power_of_two().max(2);
        Self {
            slots: vec![Self::EMPTY; slots],
            shift: 64 - slots.trailing_zeros(),
            filled: Vec::with_capacity(slots / 2),
        }
    }

    fn clear(&mut self) {
        for &i in &self.filled {
            self.slots[i as usize] = Self::EMPTY;
        }
        self.filled.clear();
    }

    /// Whether `key` was new. Holds up to half its slots; past that a key is taken as new.
    #[inline]
    fn insert(&mut self, key: u64) -> bool {
        let mask = self.slots.len() - 1;
        let mut i = (key.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> self.shift) as usize;
        for _ in 0..self.slots.len() {
            match self.slots[i] {
                Self::EMPTY => {
                    self.slots[i] = key;
                    // At most half the slots fill, so this never grows.
                    self.filled.push(i as u32);
                    return true;
                }
                k if k == key => return false,
                _ => i = (i + 1) & mask,
            }
        }
        true
    }
}

/// `v.floor() as i64` without the libm call that baseline x86-64 makes of `floor`.
#[inline]
pub(crate) fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v {
        t - 1
    } else {
        t
    }
}

/// Bits of the three cell indices (offset to be non-negative, 21 bits each) interleaved.
fn morton_key(cell: (i64, i64, i64)) -> u64 {
    let spread = |v: i64| -> u64 {
        let mut x = (v + (1 << 20)).clamp(0, (1 << 21) - 1) as u64;
        x = (x | (x << 32)) & 0x1f00000000ffff;
        x = (x | (x << 16)) & 0x1f0000ff0000ff;
        x = (x | (x << 8)) & 0x100f00f00f00f00f;
        x = (x | (x << 4)) & 0x10c30c30c30c30c3;
        (x | (x << 2)) & 0x1249249249249249
    };
    spread(cell.0) | (spread(cell.1) << 1) | (spread(cell.2) << 2)
}

/// The error-state covariance a filter starts with: tight pose and velocity, looser biases.
fn initial_covariance() -> Covariance {
    let mut covariance = Covariance::identity() * 1e-6;
    for i in 9..15 {
        covariance[(i, i)] = 1e-4;
    }
    covariance
}

/// The state's pose as the deskew's transform type.
fn iso(state: &NavState) -> RigidTransform {
    let q = state.rotation.quaternion();
    RigidTransform::new(
        DQuat::from_xyzw(q.i, q.j, q.k, q.w),
        DVec3::new(state.position.x, state.position.y, state.position.z),
    )
}

/// The inverse of [`iso`], for callers that hold glam poses.
pub fn nav_rotation(q: DQuat) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first point of each voxel in Morton order, the plain way.
    fn thin_in_one(points: &[DVec3], voxel: f64) -> Vec<DVec3> {
        let mut one = Thinning::with_capacity(points.len());
        one.thin(points, voxel);
        one.keyed.iter().map(|(_, p)| *p).collect()
    }

    #[test]
    fn thin_in_two_keeps_the_first_point_of_each_voxel() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        // Clustered points, so that many voxels have points in both halves.
        let points: Vec<DVec3> = (0..6001)
            .map(|_| DVec3::new(next() * 3.0 - 1.5, next() * 3.0, next() * 0.6) * 2.0)
            .collect();
        let mut halves = [Thinning::with_capacity(6001), Thinning::with_capacity(6001)];
        let mut out = Vec::new();
        thin_in_two(&points, 0.3, &mut halves, &mut out);
        let expected = thin_in_one(&points, 0.3);
        assert!(
            expected.len() < 3000,
            "voxels must be shared: {}",
            expected.len()
        );
        assert_eq!(out, expected);
    }
}
