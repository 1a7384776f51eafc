//! The active-scanning stages in lockstep: registered scans and odometry in, panorama,
//! uncertainty profile and motor command out. The same `StageCore`s the processes run.

use aeos_controller::{
    Controller, ControllerConfig, ControllerStage, ControllerStageError, StepReport,
};
use aeos_panorama::{BuildStats, PanoramaConfig, PanoramaError, PanoramaStage};
use aeos_types::{
    Accepts, Clock, MotorCommand, Odometry, Panorama, RegisteredScan, StageCore, UncertaintyProfile,
};
use aeos_uncertainty::{
    SampleStats, SensorFov, UncertaintyConfig, UncertaintyError, UncertaintyStage,
};

#[derive(Debug, thiserror::Error)]
pub enum ActiveError {
    #[error("panorama: {0}")]
    Panorama(#[from] PanoramaError),
    #[error("uncertainty: {0}")]
    Uncertainty(#[from] UncertaintyError),
    #[error("controller: {0}")]
    Controller(#[from] ControllerStageError),
}

impl From<aeos_controller::ControllerError> for ActiveError {
    fn from(e: aeos_controller::ControllerError) -> Self {
        ActiveError::Controller(e.into())
    }
}

/// Settings of the three stages.
#[derive(Debug, Clone)]
pub struct ActiveChainConfig {
    pub panorama: PanoramaConfig,
    pub uncertainty: UncertaintyConfig,
    pub fov: SensorFov,
    pub controller: ControllerConfig,
    /// Leave out the panorama and the uncertainty stages when the controller's policy reads
    /// neither (the fixed and random speeds): the commands are the same, bit for bit, and
    /// the panorama and profile stay empty. For runs that want only the commands, such as
    /// the evaluation; false runs every stage, as the processes do.
    pub skip_unread_stages: bool,
}

/// What one odometry message gave.
pub struct ActiveOutput<'a> {
    pub panorama: &'a Panorama,
    pub profile: &'a UncertaintyProfile,
    pub command: &'a MotorCommand,
    pub panorama_stats: BuildStats,
    pub uncertainty_stats: SampleStats,
    pub controller: Option<&'a StepReport>,
}

pub struct ActiveChain {
    panorama_stage: PanoramaStage,
    uncertainty_stage: UncertaintyStage,
    controller_stage: ControllerStage,
    panorama: Box<Panorama>,
    profile: Box<UncertaintyProfile>,
    command: MotorCommand,
    /// The policy reads no panorama or profile, and the settings let those stages out.
    skipping: bool,
}

impl ActiveChain {
    pub fn new(config: ActiveChainConfig) -> Result<Self, ActiveError> {
        let skipping = config.skip_unread_stages && !config.controller.policy.uses_solver();
        Ok(Self {
            skipping,
            panorama_stage: PanoramaStage::new(config.panorama)?,
            uncertainty_stage: UncertaintyStage::new(config.fov, config.uncertainty)?,
            controller_stage: ControllerStage::new(config.controller)?,
            panorama: bytemuck::zeroed_box(),
            profile: bytemuck::zeroed_box(),
            command: bytemuck::Zeroable::zeroed(),
        })
    }

    /// The panorama of the last step.
    pub fn panorama(&self) -> &Panorama {
        &self.panorama
    }

    /// The uncertainty profile of the last step.
    pub fn profile(&self) -> &UncertaintyProfile {
        &self.profile
    }

    /// The controller of the last step (its encoded network input, its solver).
    pub fn controller(&self) -> &Controller {
        self.controller_stage.controller()
    }

    /// The controller stage's settings.
    pub fn controller_config(&self) -> &ControllerConfig {
        self.controller_stage.controller().config()
    }

    pub fn push_registered(&mut self, scan: &RegisteredScan) {
        if !self.skipping {
            self.panorama_stage.accept(scan);
        }
    }

    /// Whether the panorama and uncertainty stages are left out
    /// ([`ActiveChainConfig::skip_unread_stages`]).
    pub fn skipping(&self) -> bool {
        self.skipping
    }

    /// Runs panorama, uncertainty and controller for `odometry`, each stamped with `clock`
    /// as it finishes, and each stage given the side inputs its process would have.
    pub fn step(
        &mut self,
        odometry: &Odometry,
        rotor_angle: f64,
        clock: &dyn Clock,
    ) -> Result<ActiveOutput<'_>, ActiveError> {
        if self.skipping {
            // What the controller takes of a profile besides its values: its time (the
            // odometry's, as the sampler sets it) and the trace the command follows.
            self.profile.time_ns = odometry.time_ns;
            self.profile.trace = odometry.trace;
            self.controller_stage.accept(odometry);
        } else {
            self.panorama_stage
                .step(odometry, &mut self.panorama, clock)?;
            self.uncertainty_stage.set_rotor_angle(rotor_angle);
            self.uncertainty_stage
                .step(&self.panorama, &mut self.profile, clock)?;
            self.controller_stage.accept(odometry);
            self.controller_stage.accept(&*self.panorama);
        }
        self.controller_stage.set_rotor_angle(rotor_angle);
        self.controller_stage
            .step(&self.profile, &mut self.command, clock)?;
        Ok(ActiveOutput {
            panorama: &self.panorama,
            profile: &self.profile,
            command: &self.command,
            panorama_stats: self.panorama_stage.last_stats(),
            uncertainty_stats: self.uncertainty_stage.last_stats(),
            controller: self.controller_stage.last_report(),
        })
    }
}
