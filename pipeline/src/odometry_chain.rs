//! Raw sensor messages -> ingest -> LIO -> `lio/odometry` and `lio/registered` messages: the
//! ingest and LIO stages the services run, in lockstep, each scan ingest sends going
//! straight into LIO.

use aeos_ingest::{IngestConfig, IngestError, IngestStage};
use aeos_lio::odometry::{Lio, LioConfig, LioError, LioEstimate};
use aeos_lio::LioStage;
use aeos_types::{
    Clock, Encoder, Imu, InPlace, LidarPacket, LidarScan, NoClock, Odometry, Outbox, RawEncoder,
    RawImu, RegisteredScan,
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
    ingest: IngestStage,
    lio: LioStage,
    imu: Imu,
    encoder: Encoder,
    scan: Box<LidarScan>,
    odometry: Box<Odometry>,
    registered: Box<RegisteredScan>,
}

impl OdometryChain {
    pub fn new(ingest: IngestConfig, lio: LioConfig) -> Result<Self, ChainError> {
        Ok(Self {
            ingest: IngestStage::new(ingest, &NoClock)?,
            lio: LioStage::new(lio),
            imu: bytemuck::Zeroable::zeroed(),
            encoder: bytemuck::Zeroable::zeroed(),
            scan: bytemuck::zeroed_box(),
            odometry: bytemuck::zeroed_box(),
            registered: bytemuck::zeroed_box(),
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
        self.lio.lio()
    }

    /// The normalised sample, as the ingest service publishes it on `imu`.
    pub fn push_raw_imu(&mut self, raw: &RawImu) -> Result<&Imu, ChainError> {
        self.ingest
            .take_imu(raw, &mut InPlace(&mut self.imu), &NoClock)?;
        self.lio.take_imu(&self.imu)?;
        Ok(&self.imu)
    }

    /// The normalised sample, as the ingest service publishes it on `encoder`.
    pub fn push_raw_encoder(&mut self, raw: &RawEncoder) -> Result<&Encoder, ChainError> {
        self.ingest
            .take_encoder(raw, &mut InPlace(&mut self.encoder), &NoClock)?;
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
        let mut to_lio = ScansToLio {
            lio: &mut self.lio,
            scan: &mut self.scan,
            odometry: &mut self.odometry,
            registered: &mut self.registered,
            clock,
            on_scan,
        };
        self.ingest.send_ready_scans(&mut to_lio, clock);
        Ok(())
    }

    /// The end of the flight: scans still waiting for encoder coverage go out.
    pub fn finish(&mut self, clock: &dyn Clock, on_scan: impl FnMut(OdometryOutput<'_>)) {
        let mut to_lio = ScansToLio {
            lio: &mut self.lio,
            scan: &mut self.scan,
            odometry: &mut self.odometry,
            registered: &mut self.registered,
            clock,
            on_scan,
        };
        self.ingest.end_of_stream(&mut to_lio, clock);
    }
}

/// Ingest's `lidar/scan` outbox in lockstep: each scan written goes through LIO at once,
/// and the scan with what LIO gave to `on_scan`.
struct ScansToLio<'a, F> {
    lio: &'a mut LioStage,
    scan: &'a mut LidarScan,
    odometry: &'a mut Odometry,
    registered: &'a mut RegisteredScan,
    clock: &'a dyn Clock,
    on_scan: F,
}

impl<F: FnMut(OdometryOutput<'_>)> Outbox<LidarScan> for ScansToLio<'_, F> {
    fn send_with(&mut self, write: &mut dyn FnMut(&mut LidarScan) -> bool) -> bool {
        if !InPlace(&mut *self.scan).send_with(write) {
            return false;
        }
        let result = self.lio.take_scan(
            self.scan,
            &mut InPlace(&mut *self.registered),
            &mut InPlace(&mut *self.odometry),
            self.clock,
        );
        (self.on_scan)(OdometryOutput {
            scan: self.scan,
            result: result.map(|estimate| (estimate, &*self.odometry, &*self.registered)),
        });
        true
    }
}
