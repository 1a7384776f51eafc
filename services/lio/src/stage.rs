//! The LIO stage: `lidar/scan` and `imu` in; `lio/registered`, then `lio/odometry`, out
//! for each scan, and the scan added to the map after both are out.

use aeos_types::{
    Clock, Imu, Inbox, Inboxes, InputErrors, LidarScan, Message, Odometry, Outbox, Outboxes,
    PipelineStage, RegisteredScan, RigidTransform, Stage, Trace,
};
use glam::DVec3;

use crate::odometry::{Lio, LioConfig, LioError, LioEstimate};
use crate::wire::{write_odometry, write_registered};

pub struct LioStage {
    lio: Lio,
    /// Scans estimated so far: the sequence number of the next outputs.
    seq: u64,
    estimate: Option<LioEstimate>,
}

impl LioStage {
    pub fn new(config: LioConfig) -> Self {
        Self {
            lio: Lio::new(config),
            seq: 0,
            estimate: None,
        }
    }

    pub fn lio(&self) -> &Lio {
        &self.lio
    }

    /// The estimate of the last scan taken, and how many scans have been estimated.
    pub fn last_estimate(&self) -> Option<(&LioEstimate, u64)> {
        self.estimate.as_ref().map(|e| (e, self.seq))
    }

    /// Starts the odometry at a known state (see [`Lio::start_at`]).
    pub fn start_at(&mut self, time_ns: u64, world_from_body: RigidTransform, velocity: DVec3) {
        self.lio.start_at(time_ns, world_from_body, velocity);
    }

    pub fn take_imu(&mut self, imu: &Imu) -> Result<(), LioError> {
        self.lio.push_imu(imu)
    }

    /// Estimates the pose at the scan's end and sends the registered scan, then the
    /// odometry, each with its trace derived from the scan's and stamped. The scan joins
    /// the map after both are sent: the map's growth is not on the way to the motor
    /// command. On error nothing is sent.
    pub fn take_scan(
        &mut self,
        scan: &LidarScan,
        registered: &mut dyn Outbox<RegisteredScan>,
        odometry: &mut dyn Outbox<Odometry>,
        clock: &dyn Clock,
    ) -> Result<&LioEstimate, LioError> {
        let estimate = self.lio.estimate_scan(scan)?;
        let (lio, seq) = (&self.lio, self.seq);
        registered.send_with(&mut |out| {
            write_registered(estimate.time_ns, lio.registered_points(), out);
            out.trace = Trace::derived(&scan.trace, seq);
            out.trace.stamp(Stage::Lio, clock.now_ns());
            true
        });
        odometry.send_with(&mut |out| {
            write_odometry(&estimate, out);
            out.trace = Trace::derived(&scan.trace, seq);
            out.trace.stamp(Stage::Lio, clock.now_ns());
            true
        });
        self.seq += 1;
        self.lio.add_scan_to_map();
        Ok(self.estimate.insert(estimate))
    }

    fn take_imus(&mut self, input: &mut dyn Inbox<Imu>, errors: &mut dyn InputErrors) {
        input.drain(&mut |imu| {
            if let Err(e) = self.take_imu(imu) {
                errors.report(Imu::TOPIC, &e);
            }
        });
    }
}

impl PipelineStage for LioStage {
    const NAME: &'static str = "lio";
    type Inputs = (LidarScan, Imu);
    type Outputs = (RegisteredScan, Odometry);
    /// Only the scans' gaps count: `imu` carries the raw samples' numbers, so its gaps
    /// include the samples ingest rejected (and counted).
    const GAP_COUNTED_INPUTS: usize = 1;

    /// Before each scan is taken the IMU is drained again: ingest sends a scan's IMU
    /// samples before the scan, so the odometry sees them in the same order as lockstep
    /// does, however the two topics' wake-ups interleave.
    fn turn(
        &mut self,
        (scans, imu): Inboxes<'_, Self>,
        (registered, odometry): Outboxes<'_, Self>,
        clock: &dyn Clock,
        errors: &mut dyn InputErrors,
    ) {
        self.take_imus(imu, errors);
        scans.clear_wakeups();
        while scans.take_one(&mut |scan| {
            self.take_imus(imu, errors);
            if let Err(e) = self.take_scan(scan, registered, odometry, clock) {
                errors.report(LidarScan::TOPIC, &e);
            }
        }) {}
    }
}
