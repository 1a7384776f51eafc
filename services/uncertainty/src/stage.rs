//! The uncertainty sampler as a pipeline stage: the encoder's newest angle as a side
//! input, one `control/uncertainty` profile per `map/panorama`.

use aeos_types::{Accepts, Clock, Encoder, Panorama, Stage, StageCore, Trace, UncertaintyProfile};

use crate::{SampleStats, SensorFov, UncertaintyConfig, UncertaintyError, UncertaintySampler};

pub struct UncertaintyStage {
    sampler: UncertaintySampler,
    rotor_angle: f64,
    seq: u64,
    last: SampleStats,
}

impl UncertaintyStage {
    pub fn new(fov: SensorFov, config: UncertaintyConfig) -> Result<Self, UncertaintyError> {
        Ok(Self {
            sampler: UncertaintySampler::new(fov, config)?,
            rotor_angle: 0.0,
            seq: 0,
            last: SampleStats::default(),
        })
    }

    /// The rotor angle (rad) the next profile starts at.
    pub fn set_rotor_angle(&mut self, rotor_angle: f64) {
        self.rotor_angle = rotor_angle;
    }

    /// What the last sampling found.
    pub fn last_stats(&self) -> SampleStats {
        self.last
    }
}

impl Accepts<Encoder> for UncertaintyStage {
    fn accept(&mut self, encoder: &Encoder) {
        self.rotor_angle = encoder.angle;
    }
}

impl StageCore for UncertaintyStage {
    const NAME: &'static str = "uncertainty";
    type Input = Panorama;
    type Output = UncertaintyProfile;
    type SideInputs = (Encoder,);
    type Error = UncertaintyError;

    fn step(
        &mut self,
        panorama: &Panorama,
        out: &mut UncertaintyProfile,
        clock: &dyn Clock,
    ) -> Result<(), UncertaintyError> {
        self.last = self.sampler.sample(panorama, self.rotor_angle, None, out)?;
        out.trace = Trace::derived(&panorama.trace, self.seq);
        out.trace.stamp(Stage::Uncertainty, clock.now_ns());
        self.seq += 1;
        Ok(())
    }
}
