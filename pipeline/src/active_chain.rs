//! The active-scanning stages in lockstep: registered scans and odometry in, panorama,
//! uncertainty profile and motor command out.

use aeos_controller::{Controller, ControllerConfig, ControllerError, StepReport};
use aeos_panorama::{BuildStats, PanoramaBuilder, PanoramaConfig, PanoramaError};
use aeos_types::{
    Clock, MotorCommand, Odometry, Panorama, RegisteredScan, Stage, UncertaintyProfile,
};
use aeos_uncertainty::{
    SampleStats, SensorFov, UncertaintyConfig, UncertaintyError, UncertaintySampler,
};

use crate::stages::{build_panorama, control, sample_uncertainty};

#[derive(Debug, thiserror::Error)]
pub enum ActiveError {
    #[error("panorama: {0}")]
    Panorama(#[from] PanoramaError),
    #[error("uncertainty: {0}")]
    Uncertainty(#[from] UncertaintyError),
    #[error("controller: {0}")]
    Controller(#[from] ControllerError),
}

/// Settings of the three stages.
#[derive(Debug, Clone)]
pub struct ActiveChainConfig {
    pub panorama: PanoramaConfig,
    pub uncertainty: UncertaintyConfig,
    pub fov: SensorFov,
    pub controller: ControllerConfig,
}

/// What one odometry message gave.
pub struct ActiveOutput<'a> {
    pub panorama: &'a Panorama,
    pub profile: &'a UncertaintyProfile,
    pub command: &'a MotorCommand,
    pub panorama_stats: BuildStats,
    pub uncertainty_stats: SampleStats,
    pub controller: StepReport,
}

pub struct ActiveChain {
    builder: PanoramaBuilder,
    sampler: UncertaintySampler,
    controller: Controller,
    panorama: Box<Panorama>,
    profile: Box<UncertaintyProfile>,
    command: MotorCommand,
    seq: u64,
}

impl ActiveChain {
    pub fn new(config: ActiveChainConfig) -> Result<Self, ActiveError> {
        Ok(Self {
            builder: PanoramaBuilder::new(config.panorama)?,
            sampler: UncertaintySampler::new(config.fov, config.uncertainty)?,
            controller: Controller::from_config(config.controller)?,
            panorama: bytemuck::zeroed_box(),
            profile: bytemuck::zeroed_box(),
            command: bytemuck::Zeroable::zeroed(),
            seq: 0,
        })
    }

    pub fn push_registered(&mut self, scan: &RegisteredScan) {
        self.builder.push_scan(scan);
    }

    /// Runs panorama, uncertainty and controller for `odometry`, stamping each stage with
    /// `clock` as it finishes (a lockstep run measures its stages this way).
    pub fn step(
        &mut self,
        odometry: &Odometry,
        rotor_angle: f64,
        clock: &dyn Clock,
    ) -> Result<ActiveOutput<'_>, ActiveError> {
        let seq = self.seq;
        let panorama_stats = build_panorama(&mut self.builder, odometry, seq, &mut self.panorama)?;
        self.panorama.trace.stamp(Stage::Panorama, clock.now_ns());
        let uncertainty_stats = sample_uncertainty(
            &mut self.sampler,
            &self.panorama,
            rotor_angle,
            None,
            seq,
            &mut self.profile,
        )?;
        self.profile.trace.stamp(Stage::Uncertainty, clock.now_ns());
        let report = control(
            &mut self.controller,
            odometry,
            Some(&self.profile),
            Some(&self.panorama),
            rotor_angle,
            seq,
            &mut self.command,
        )?;
        self.command.trace.stamp(Stage::Controller, clock.now_ns());
        self.seq += 1;
        Ok(ActiveOutput {
            panorama: &self.panorama,
            profile: &self.profile,
            command: &self.command,
            panorama_stats,
            uncertainty_stats,
            controller: report,
        })
    }
}
