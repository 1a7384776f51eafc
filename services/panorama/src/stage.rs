//! The panorama as a pipeline stage: `lio/registered` scans in as a side input, one
//! `map/panorama` per `lio/odometry`.

use aeos_types::{
    Accepts, Clock, Odometry, Panorama, RegisteredScan, RigidTransform, Stage, StageCore, Trace,
};

use crate::{BuildStats, PanoramaBuilder, PanoramaConfig, PanoramaError};

pub struct PanoramaStage {
    builder: PanoramaBuilder,
    seq: u64,
    last: BuildStats,
}

impl PanoramaStage {
    pub fn new(config: PanoramaConfig) -> Result<Self, PanoramaError> {
        Ok(Self {
            builder: PanoramaBuilder::new(config)?,
            seq: 0,
            last: BuildStats::default(),
        })
    }

    /// What the last build used and produced.
    pub fn last_stats(&self) -> BuildStats {
        self.last
    }
}

impl Accepts<RegisteredScan> for PanoramaStage {
    fn accept(&mut self, scan: &RegisteredScan) {
        self.builder.push_scan(scan);
    }
}

impl StageCore for PanoramaStage {
    const NAME: &'static str = "panorama";
    type Input = Odometry;
    type Output = Panorama;
    type SideInputs = (RegisteredScan,);
    type Error = PanoramaError;

    /// The panorama seen from the odometry's pose (the registered scans accepted before).
    fn step(
        &mut self,
        odometry: &Odometry,
        out: &mut Panorama,
        clock: &dyn Clock,
    ) -> Result<(), PanoramaError> {
        let world_from_body =
            RigidTransform::from_position_xyzw(odometry.position, odometry.orientation);
        self.last = self
            .builder
            .build(&world_from_body, odometry.time_ns, out)?;
        out.trace = Trace::derived(&odometry.trace, self.seq);
        out.trace.stamp(Stage::Panorama, clock.now_ns());
        self.seq += 1;
        Ok(())
    }
}
