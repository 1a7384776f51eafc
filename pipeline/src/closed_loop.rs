//! The closed loop in lockstep: sim -> ingest -> LIO -> panorama -> uncertainty ->
//! controller -> motor -> sim, one control period (one scan) per [`ClosedLoop::step`].
//! `aeos fly --lockstep`, the benches, the evaluation and the training all drive this type.

use std::sync::Arc;

use aeos_ingest::IngestConfig;
use aeos_lio::odometry::LioConfig;
use aeos_sim::motion::{MotionState, Trajectory};
use aeos_sim::scene::Scene;
use aeos_sim::{SensorFrame, Sim, SimConfig, SimError};
use aeos_types::{
    Clock, Encoder, GroundTruth, LidarPacket, MotorCommand, Odometry, RegisteredScan, Stage,
    UncertaintyProfile,
};

use crate::{ActiveChain, ActiveChainConfig, ActiveError, ChainError, OdometryChain};

/// Where the flight joins its trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// At the trajectory's start; the odometry levels itself on its first IMU samples, as
    /// it does on a real drone at rest.
    AtRest,
    /// At this sensor time (rounded up to a whole scan period), with the odometry started
    /// from the true state there: how a held-out part of a flight is flown.
    FromTruth { at_ns: u64 },
}

/// Everything a closed-loop flight is set up with.
#[derive(Debug, Clone)]
pub struct ClosedLoopConfig {
    /// The simulator, with the sensor model every stage shares. Its `start_ns` is set from
    /// `start`.
    pub sim: SimConfig,
    pub ingest: IngestConfig,
    pub lio: LioConfig,
    /// The active-scanning stages; `None` flies the odometry alone and the rotor obeys only
    /// the commands given to [`ClosedLoop::step`].
    pub active: Option<ActiveChainConfig>,
    pub start: Start,
}

#[derive(Debug, thiserror::Error)]
pub enum ClosedLoopError {
    #[error("simulator: {0}")]
    Sim(#[from] SimError),
    #[error(transparent)]
    Chain(#[from] ChainError),
    #[error(transparent)]
    Active(#[from] ActiveError),
    #[error("recording the flight: {0}")]
    Record(Box<dyn std::error::Error + Send + Sync>),
}

/// A message the loop produced, in the order the pipeline produces them.
#[derive(Clone, Copy)]
pub enum Produced<'a> {
    Encoder(&'a Encoder),
    Registered(&'a RegisteredScan),
    Odometry(&'a Odometry),
    Profile(&'a UncertaintyProfile),
    Command(&'a MotorCommand),
    /// The end of each control period.
    GroundTruth(&'a GroundTruth),
    /// A scan through the LIO: its points, the wall and process CPU time of ingest's
    /// release and the odometry (from the clock; 0 without one), and whether it was used.
    Scan(ScanReport),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanReport {
    pub points: usize,
    pub wall_ns: u64,
    pub cpu_ns: u64,
    pub estimated: bool,
}

/// Takes what the loop produces: a flight log, a trajectory, or nothing.
pub trait Recorder {
    fn record(
        &mut self,
        produced: Produced<'_>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>>;
}

/// Records nothing (training, evaluation).
pub struct NoRecorder;

impl Recorder for NoRecorder {
    fn record(&mut self, _: Produced<'_>) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        Ok(())
    }
}

/// What one control period gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// Sensor time at the end of the period.
    pub time_ns: u64,
    /// The controller's command from this period's scan, if one completed; it is applied
    /// when given to the next [`ClosedLoop::step`].
    pub command: Option<f64>,
    /// Scans the odometry estimated, and those it skipped.
    pub scans_estimated: u32,
    pub scans_failed: u32,
    /// Wall time the simulator took for the period (from the clock; 0 without one).
    pub sim_ns: u64,
}

/// The simulator and every stage core in one process, deterministic.
pub struct ClosedLoop {
    config: ClosedLoopConfig,
    scene: Arc<Scene>,
    trajectory: Trajectory,
    sim: Sim,
    frame: SensorFrame,
    odometry: OdometryChain,
    active: Option<ActiveChain>,
    packet: Box<LidarPacket>,
    truth: GroundTruth,
    rotor_angle: f64,
}

impl ClosedLoop {
    pub fn new(
        scene: Arc<Scene>,
        trajectory: Trajectory,
        config: ClosedLoopConfig,
    ) -> Result<Self, ClosedLoopError> {
        let (sim, odometry, active) = build(&scene, &trajectory, &config)?;
        Ok(Self {
            frame: sim.new_frame(),
            sim,
            odometry,
            active,
            scene,
            trajectory,
            config,
            packet: bytemuck::zeroed_box(),
            truth: bytemuck::Zeroable::zeroed(),
            rotor_angle: 0.0,
        })
    }

    /// Back to the start, as if just built: the same flight again, or another with `start`.
    pub fn reset(&mut self, start: Start) -> Result<(), ClosedLoopError> {
        self.config.start = start;
        let (sim, odometry, active) = build(&self.scene, &self.trajectory, &self.config)?;
        self.frame = sim.new_frame();
        self.sim = sim;
        self.odometry = odometry;
        self.active = active;
        self.truth = bytemuck::Zeroable::zeroed();
        self.rotor_angle = 0.0;
        Ok(())
    }

    /// Applies `command` (rad/s; `None` keeps the last one) and flies one control period:
    /// the sensors' messages go through ingest and the odometry, and every completed scan
    /// through the active stages. `None` once the trajectory is over.
    pub fn step(
        &mut self,
        command: Option<f64>,
        clock: &dyn Clock,
        recorder: &mut dyn Recorder,
    ) -> Result<Option<StepOutput>, ClosedLoopError> {
        let sim_started = clock.now_ns();
        let stepped = self.sim.step(command, &mut self.frame)?;
        let sim_ns = clock.now_ns().saturating_sub(sim_started);
        if !stepped {
            return Ok(None);
        }
        for raw in &self.frame.imu {
            if let Err(e) = self.odometry.push_raw_imu(raw) {
                tracing::warn!("sensor/imu: {e}");
            }
        }
        for raw in &self.frame.encoder {
            match self.odometry.push_raw_encoder(raw) {
                Ok(encoder) => {
                    self.rotor_angle = encoder.angle;
                    record(recorder, Produced::Encoder(encoder))?;
                }
                Err(e) => tracing::warn!("sensor/encoder: {e}"),
            }
        }
        let mut out = StepOutput {
            time_ns: self.frame.end_ns,
            command: None,
            scans_estimated: 0,
            scans_failed: 0,
            sim_ns,
        };
        let mut failure: Option<ClosedLoopError> = None;
        for packet in self.frame.packets() {
            let used = aeos_types::Message::used_len(packet);
            bytemuck::bytes_of_mut(&mut *self.packet)[..used]
                .copy_from_slice(&bytemuck::bytes_of(packet)[..used]);
            self.packet.trace.stamp(Stage::Source, clock.now_ns());
            let (cpu_before, wall_before) = (aeos_types::clock::process_cpu_ns(), clock.now_ns());
            let active = &mut self.active;
            let rotor_angle = self.rotor_angle;
            let pushed = self.odometry.push_packet(&self.packet, clock, |scan| {
                if failure.is_some() {
                    return;
                }
                let step = || -> Result<(), ClosedLoopError> {
                    let report = ScanReport {
                        points: scan.scan.points().len(),
                        wall_ns: clock.now_ns().saturating_sub(wall_before),
                        cpu_ns: aeos_types::clock::process_cpu_ns().saturating_sub(cpu_before),
                        estimated: scan.result.is_ok(),
                    };
                    record(recorder, Produced::Scan(report))?;
                    let (_, odometry, registered) = match scan.result {
                        Ok(ok) => ok,
                        Err(e) => {
                            tracing::warn!("lidar/scan: {e}");
                            out.scans_failed += 1;
                            return Ok(());
                        }
                    };
                    out.scans_estimated += 1;
                    record(recorder, Produced::Registered(registered))?;
                    record(recorder, Produced::Odometry(odometry))?;
                    if let Some(active) = active.as_mut() {
                        active.push_registered(registered);
                        let outputs = active.step(odometry, rotor_angle, clock)?;
                        out.command = Some(outputs.command.angular_velocity);
                        record(recorder, Produced::Profile(outputs.profile))?;
                        record(recorder, Produced::Command(outputs.command))?;
                    }
                    Ok(())
                };
                if let Err(e) = step() {
                    failure = Some(e);
                }
            });
            if let Err(e) = pushed {
                tracing::warn!("sensor/lidar: {e}");
            }
            if let Some(e) = failure.take() {
                return Err(e);
            }
        }
        self.frame.write_ground_truth(&mut self.truth);
        record(recorder, Produced::GroundTruth(&self.truth))?;
        Ok(Some(out))
    }

    /// The truth at the end of the last period (zeroed before the first).
    pub fn ground_truth(&self) -> &GroundTruth {
        &self.truth
    }

    /// The true body motion at any time of the trajectory.
    pub fn true_state_at(&self, time_ns: u64) -> MotionState {
        self.trajectory.state_at(time_ns)
    }

    /// Sensor time at the end of the last period (the start before the first).
    pub fn time_ns(&self) -> u64 {
        self.sim.time_ns()
    }

    /// True once the whole trajectory has been flown.
    pub fn finished(&self) -> bool {
        self.sim.finished()
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    pub fn odometry(&self) -> &OdometryChain {
        &self.odometry
    }

    /// The active stages, if the loop has them: their last panorama, profile and command.
    pub fn active(&self) -> Option<&ActiveChain> {
        self.active.as_ref()
    }

    pub fn config(&self) -> &ClosedLoopConfig {
        &self.config
    }
}

fn record(recorder: &mut dyn Recorder, produced: Produced<'_>) -> Result<(), ClosedLoopError> {
    recorder.record(produced).map_err(ClosedLoopError::Record)
}

fn build(
    scene: &Arc<Scene>,
    trajectory: &Trajectory,
    config: &ClosedLoopConfig,
) -> Result<(Sim, OdometryChain, Option<ActiveChain>), ClosedLoopError> {
    let mut sim_config = config.sim.clone();
    sim_config.start_ns = match config.start {
        Start::AtRest => None,
        Start::FromTruth { at_ns } => Some(at_ns),
    };
    let sim = Sim::new(scene.clone(), trajectory.clone(), sim_config)?;
    let mut odometry = OdometryChain::new(config.ingest.clone(), config.lio)?;
    if let Start::FromTruth { .. } = config.start {
        let start_ns = sim.time_ns();
        let truth = trajectory.state_at(start_ns);
        odometry.start_lio_at(start_ns, truth.pose, truth.velocity);
    }
    let active = config.active.clone().map(ActiveChain::new).transpose()?;
    Ok((sim, odometry, active))
}
