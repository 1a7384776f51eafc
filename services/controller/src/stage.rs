//! The controller as a pipeline stage: the newest odometry, panorama (what the network
//! reads of it) and encoder angle as side inputs, the first two waking it, one
//! `control/motor` command per `control/uncertainty` profile.

use aeos_types::{
    Accepts, Clock, Encoder, MotorCommand, Odometry, Panorama, Stage, StageCore, Trace,
    UncertaintyProfile,
};

use crate::{Controller, ControllerConfig, ControllerError, ControllerInputs, StepReport};

#[derive(Debug, thiserror::Error)]
pub enum ControllerStageError {
    #[error("no odometry yet")]
    NoOdometry,
    #[error(transparent)]
    Controller(#[from] ControllerError),
}

pub struct ControllerStage {
    controller: Controller,
    odometry: Option<Box<Odometry>>,
    /// Only what the network reads is kept of each panorama: a whole one is a megabyte.
    panorama: Box<Panorama>,
    have_panorama: bool,
    rotor_angle: f64,
    seq: u64,
    last: Option<StepReport>,
}

impl ControllerStage {
    pub fn new(config: ControllerConfig) -> Result<Self, ControllerError> {
        Ok(Self {
            controller: Controller::from_config(config)?,
            odometry: None,
            panorama: bytemuck::zeroed_box(),
            have_panorama: false,
            rotor_angle: 0.0,
            seq: 0,
            last: None,
        })
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    pub fn set_rotor_angle(&mut self, rotor_angle: f64) {
        self.rotor_angle = rotor_angle;
    }

    /// What the last command came from.
    pub fn last_report(&self) -> Option<&StepReport> {
        self.last.as_ref()
    }
}

impl Accepts<Encoder> for ControllerStage {
    fn accept(&mut self, encoder: &Encoder) {
        self.rotor_angle = encoder.angle;
    }
}

impl Accepts<Odometry> for ControllerStage {
    fn accept(&mut self, odometry: &Odometry) {
        match &mut self.odometry {
            Some(kept) => **kept = *odometry,
            None => self.odometry = Some(Box::new(*odometry)),
        }
    }
}

impl Accepts<Panorama> for ControllerStage {
    fn accept(&mut self, panorama: &Panorama) {
        self.panorama.trace = panorama.trace;
        self.panorama.time_ns = panorama.time_ns;
        self.panorama.body_position = panorama.body_position;
        self.panorama.body_orientation = panorama.body_orientation;
        self.panorama.depth_lo = panorama.depth_lo;
        self.have_panorama = true;
    }
}

impl StageCore for ControllerStage {
    const NAME: &'static str = "controller";
    type Input = UncertaintyProfile;
    type Output = MotorCommand;
    type SideInputs = (Odometry, Panorama, Encoder);
    type Error = ControllerStageError;
    /// The odometry and the panorama come a millisecond or more before the profile made
    /// from them; taking the panorama in at the profile cost 17 us of its latency.
    const WAKING_SIDE_INPUTS: usize = 2;

    /// The command from the newest inputs; its trace follows the profile, which carries
    /// the whole chain's stamps.
    fn step(
        &mut self,
        profile: &UncertaintyProfile,
        out: &mut MotorCommand,
        clock: &dyn Clock,
    ) -> Result<(), ControllerStageError> {
        let odometry = self
            .odometry
            .as_deref()
            .ok_or(ControllerStageError::NoOdometry)?;
        let inputs = ControllerInputs {
            odometry,
            profile: Some(profile),
            panorama: self.have_panorama.then_some(&*self.panorama),
            rotor_angle: self.rotor_angle,
            time_ns: profile.time_ns,
        };
        self.last = Some(self.controller.step(&inputs, out)?);
        out.trace = Trace::derived(&profile.trace, self.seq);
        out.time_ns = profile.time_ns;
        out.trace.stamp(Stage::Controller, clock.now_ns());
        self.seq += 1;
        Ok(())
    }
}
