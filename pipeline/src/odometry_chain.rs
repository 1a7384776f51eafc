//! Raw sensor messages -> ingest -> LIO -> `lio/odometry` and `lio/registered` messages.

use aeos_ingest::{Ingest, IngestConfig, IngestError};
use aeos_lio::odometry::{Lio, LioConfig, LioError, LioEstimate};
use aeos_lio::wire::{write_odometry, write_registered};
use aeos_types::{
    Clock, Encoder, Imu, LidarPacket, LidarScan, Odometry, RawEncoder, RawImu, RegisteredScan,
    Stage, Trace,
};

#[derive(Debug, thiserror::Error)]
pub enum ChainError {
    #[error("ingest: {0}")]
    Ingest(#[from] IngestError),
    #[error("lio: {0}")]
    Lio(#[from] LioError),
}

/// What one scan gave: the scan, and the odometry and registered scan, or why LIO skipped it.
pub struct OdometryOutput<'a> {
    pub scan: &'a LidarScan,
    pub result: Result<(&'a LioEstimate, &'a Odometry, &'a RegisteredScan), LioError>,
}

/// Ingest and LIO in lockstep, writing the messages the two services publish (traces
/// derived the same way; the stages' wall-clock stamps are left 0).
pub struct OdometryChain {
    ingest: Ingest,
    lio: Lio,
    imu: Imu,
    encoder: Encoder,
    scan: Box<LidarScan>,
    odometry: Box<Odometry>,
    registered: Box<RegisteredScan>,
    estimate: Option<LioEstimate>,
    emitted: u64,
}

impl OdometryChain {
    pub fn new(ingest: IngestConfig, lio: LioConfig) -> Result<Self, ChainError> {
        Ok(Self {
            ingest: Ingest::new(ingest)?,
            lio: Lio::new(lio),
            imu: bytemuck::Zeroable::zeroed(),
            encoder: bytemuck::Zeroable::zeroed(),
            scan: bytemuck::zeroed_box(),
            odometry: bytemuck::zeroed_box(),
            registered: bytemuck::zeroed_box(),
            estimate: None,
            emitted: 0,
        })
    }

    /// Starts the odometry at a known state (see [`Lio::start_at`]).
    pub fn start_lio_at(
        &mut self,
        time_ns: u64,
        world_from_body: aeos_types::RigidTransform,
        velocity: glam::DVec3,
    ) {
        self.lio.start_at(time_ns, world_from_body, velocity);
    }

    pub fn lio(&self) -> &Lio {
        &self.lio
    }

    /// The normalised sample, as the ingest service publishes it on `imu`.
    pub fn push_raw_imu(&mut self, raw: &RawImu) -> Result<&Imu, ChainError> {
        self.ingest.push_imu(raw, &mut self.imu)?;
        self.lio.push_imu(&self.imu)?;
        Ok(&self.imu)
    }

    /// The normalised sample, as the ingest service publishes it on `encoder`.
    pub fn push_raw_encoder(&mut self, raw: &RawEncoder) -> Result<&Encoder, ChainError> {
        self.ingest.push_encoder(raw, &mut self.encoder)?;
        Ok(&self.encoder)
    }

    /// Feeds a packet; every scan it completes goes through LIO and to `on_scan`. The
    /// ingest and LIO stages of each scan's messages are stamped with `clock` as they
    /// finish, the way the services do (a clock that reads 0 leaves them unstamped).
    pub fn push_packet(
        &mut self,
        packet: &LidarPacket,
        clock: &dyn Clock,
        on_scan: impl FnMut(OdometryOutput<'_>),
    ) -> Result<(), ChainError> {
        self.ingest.push_packet(packet)?;
        self.take_scans(clock, on_scan);
        Ok(())
    }

    /// The end of the flight: scans still waiting for encoder coverage go out.
    pub fn finish(&mut self, clock: &dyn Clock, on_scan: impl FnMut(OdometryOutput<'_>)) {
        self.ingest.finish();
        self.take_scans(clock, on_scan);
    }

    fn take_scans(&mut self, clock: &dyn Clock, mut on_scan: impl FnMut(OdometryOutput<'_>)) {
        while self.ingest.take_scan(&mut self.scan) {
            let ingest_done = clock.now_ns();
            if ingest_done != 0 {
                self.scan.trace.stamp(Stage::Ingest, ingest_done);
            }
            match self.lio.process_scan(&self.scan) {
                Ok(estimate) => {
                    write_registered(
                        estimate.time_ns,
                        self.lio.registered_points(),
                        &mut self.registered,
                    );
                    self.registered.trace = Trace::derived(&self.scan.trace, self.emitted);
                    write_odometry(&estimate, &mut self.odometry);
                    self.odometry.trace = Trace::derived(&self.scan.trace, self.emitted);
                    self.emitted += 1;
                    let lio_done = clock.now_ns();
                    if lio_done != 0 {
                        self.registered.trace.stamp(Stage::Lio, lio_done);
                        self.odometry.trace.stamp(Stage::Lio, lio_done);
                    }
                    let estimate = &*self.estimate.insert(estimate);
                    on_scan(OdometryOutput {
                        scan: &self.scan,
                        result: Ok((estimate, &self.odometry, &self.registered)),
                    });
                }
                Err(e) => on_scan(OdometryOutput {
                    scan: &self.scan,
                    result: Err(e),
                }),
            }
        }
    }
}
