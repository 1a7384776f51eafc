use std::time::Duration;

use aeos_bus::{monotonic_ns, sleep_until, Bus, Publisher, ServiceCounters, StatusReporter};
use aeos_sim::{Sim, SimConfig};
use aeos_types::{GroundTruth, LidarPacket, Message, MotorCommand, RawEncoder, RawImu, Stage};
use serde::{Deserialize, Serialize};

use std::net::Ipv4Addr;

use aeos_livox::emulator::Mid360Emulator;
use aeos_livox::TimestampType;
use aeos_sim::FlightPlan;
use aeos_types::SensorModel;
use anyhow::Context;

/// `[sim]` of the onboard configuration: what `aeos service sim` flies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimServiceConfig {
    /// A generated scene (default "road-tunnel").
    pub scene: String,
    pub seed: u64,
    /// Time factor against real time (default 1.0).
    pub speed: f64,
    /// Rotor speed until the first `control/motor` command arrives, rad/s (default 8).
    pub initial_rotor_speed: f64,
    /// Seconds to fly (default: the whole flight).
    pub duration_s: Option<f64>,
    /// A real map (PCD, PLY, LAS/LAZ) to fly instead of the scene, with `trajectory`.
    pub map: Option<std::path::PathBuf>,
    /// The TUM trajectory flown through `map`.
    pub trajectory: Option<std::path::PathBuf>,
    /// A logged flight (TUM) whose speed over time is flown along the scene's path.
    pub motion: Option<std::path::PathBuf>,
    /// Fly the scene's path as a pilot would: speed changes, hovers, looking around
    /// (default false: one cruise speed, the nose on the path).
    pub human_like: bool,
    /// Where the LiDAR and IMU go: `bus` (default: `sensor/lidar` and `sensor/imu`) or
    /// `livox-udp` (Mid-360 datagrams on loopback from the ports of `[livox]`, for
    /// `aeos service livox` to receive; the simulator waits up to 10 s for its
    /// configuration command first). The encoder and the truth stay on the bus.
    pub output: SimOutput,
    /// A path to link a pseudo-terminal at, with a simulated rotor MCU behind it
    /// (docs/rotor-link.md): the motor then turns as the commands that reach the MCU over
    /// the serial line say, for `aeos service rotor` (with `[rotor] port` this path and
    /// `publish_samples = false`) to drive. Default: none, `control/motor` straight.
    pub rotor_link: Option<std::path::PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SimOutput {
    Bus,
    LivoxUdp,
}

impl Default for SimServiceConfig {
    fn default() -> Self {
        Self {
            scene: "road-tunnel".to_string(),
            seed: 1,
            speed: 1.0,
            initial_rotor_speed: 8.0,
            duration_s: None,
            map: None,
            trajectory: None,
            motion: None,
            human_like: false,
            output: SimOutput::Bus,
            rotor_link: None,
        }
    }
}

/// The simulator as a process: publishes `sensor/*` and `sim/ground_truth` on the sensors'
/// own schedule, and turns the rotor as `control/motor` says.
pub fn run(
    bus: &Bus,
    config: SimServiceConfig,
    sensor: SensorModel,
    livox: &aeos_livox::LivoxConfig,
) -> anyhow::Result<()> {
    if !(config.speed > 0.0 && config.speed.is_finite()) {
        anyhow::bail!(
            "[sim] speed must be a positive factor, got {}",
            config.speed
        );
    }
    let flight = FlightPlan {
        scene: Some(config.scene.clone()),
        map: config.map.clone(),
        trajectory: config.trajectory.clone(),
        motion: config.motion.clone(),
        seed: config.seed,
        human_like: config.human_like,
    };
    let (scene, trajectory) = flight.load()?;
    let sim_config = SimConfig {
        sensor,
        seed: config.seed,
        initial_rotor_speed: config.initial_rotor_speed,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(scene, trajectory, sim_config)?;
    let mut frame = sim.new_frame();
    let sensors = match config.output {
        SimOutput::Bus => Sensors::Bus {
            packets: Box::new(bus.publisher::<LidarPacket>()?),
            imu: Box::new(bus.publisher::<RawImu>()?),
        },
        SimOutput::LivoxUdp => Sensors::Livox(Box::new(
            Mid360Emulator::bind(Ipv4Addr::LOCALHOST, livox, TimestampType::Ptp)
                .context("sim: the Mid-360's ports for output = \"livox-udp\"")?,
        )),
    };
    let mut out = Outputs {
        sensors,
        encoder: bus.publisher::<RawEncoder>()?,
        truth: bus.publisher::<GroundTruth>()?,
    };
    let commands = bus.subscriber::<MotorCommand>()?;
    let rotor_link = match &config.rotor_link {
        Some(path) => Some(crate::services::sim_rotor_link::SimRotorLink::start(path)?),
        None => None,
    };
    let mut status = StatusReporter::new(bus, "sim", Duration::from_secs(1))?;
    match &mut out.sensors {
        Sensors::Bus { packets, .. } => wait_for_ingest(bus, packets),
        Sensors::Livox(emulator) => wait_for_driver(bus, emulator)?,
    }
    let mut command = None;
    let t0 = sim.time_ns();
    let wall0 = monotonic_ns() + 100_000_000;
    let deadline = |t: u64| wall0 + ((t - t0) as f64 / config.speed) as u64;
    tracing::info!("sim: flying {} with {}", sim.scene().name, sim.model().name);
    let end_ns = config
        .duration_s
        .map_or(u64::MAX, |s| t0.saturating_add((s.max(0.0) * 1e9) as u64));
    while !bus.termination_requested() && sim.time_ns() < end_ns {
        match &rotor_link {
            None => {
                commands.drain(|c| command = Some(c.angular_velocity))?;
            }
            Some(link) => {
                commands.drain(|_| {})?;
                if let Some(speed) = link.latest_speed() {
                    command = Some(speed);
                }
            }
        }
        if !sim.step(command, &mut frame)? {
            tracing::info!("sim: the flight is over");
            break;
        }
        out.publish_frame(&frame, &deadline)?;
        status.maybe_report(&ServiceCounters {
            messages_in: commands.stats().received,
            messages_out: out.sent(),
            drops: out.dropped(),
            ..ServiceCounters::default()
        });
    }
    Ok(())
}

/// Where the LiDAR packets and IMU samples go.
enum Sensors {
    Bus {
        packets: Box<Publisher<LidarPacket>>,
        imu: Box<Publisher<RawImu>>,
    },
    Livox(Box<Mid360Emulator>),
}

struct Outputs {
    sensors: Sensors,
    encoder: Publisher<RawEncoder>,
    truth: Publisher<GroundTruth>,
}

impl Outputs {
    /// Publishes the frame's messages in time order, each when its data is complete.
    fn publish_frame(
        &mut self,
        frame: &aeos_sim::SensorFrame,
        deadline: &dyn Fn(u64) -> u64,
    ) -> anyhow::Result<()> {
        let (mut i, mut e, mut p) = (0, 0, 0);
        let packets = &frame.packets[..frame.packet_count];
        loop {
            let times = [
                frame.imu.get(i).map(|m| m.time_ns),
                frame.encoder.get(e).map(|m| m.time_ns),
                packets.get(p).map(|m| m.time_ns()),
            ];
            let Some((which, t)) = times
                .iter()
                .enumerate()
                .filter_map(|(k, t)| t.map(|t| (k, t)))
                .min_by_key(|x| x.1)
            else {
                break;
            };
            sleep_until(deadline(t));
            let now = monotonic_ns();
            match which {
                0 => {
                    let mut m = frame.imu[i];
                    m.trace.stamp(Stage::Source, now);
                    match &mut self.sensors {
                        Sensors::Bus { imu, .. } => {
                            imu.publish_copy(&m)?;
                        }
                        Sensors::Livox(emulator) => emulator.send_imu(&m)?,
                    }
                    i += 1;
                }
                1 => {
                    let mut m = frame.encoder[e];
                    m.trace.stamp(Stage::Source, now);
                    self.encoder.publish_copy(&m)?;
                    e += 1;
                }
                _ => {
                    match &mut self.sensors {
                        Sensors::Bus { packets: out, .. } => {
                            let mut loan = out.loan_zeroed()?;
                            let used = packets[p].used_len();
                            bytemuck::bytes_of_mut(&mut *loan)[..used]
                                .copy_from_slice(&bytemuck::bytes_of(&*packets[p])[..used]);
                            loan.trace.stamp(Stage::Source, now);
                            loan.send()?;
                        }
                        Sensors::Livox(emulator) => {
                            emulator.send_points(&packets[p])?;
                            emulator.serve_commands()?;
                        }
                    }
                    p += 1;
                }
            }
        }
        let mut truth = self.truth.loan_zeroed()?;
        frame.write_ground_truth(&mut truth);
        truth.trace.stamp(Stage::Source, monotonic_ns());
        truth.send()?;
        Ok(())
    }

    fn sent(&self) -> u64 {
        let sensors = match &self.sensors {
            Sensors::Bus { packets, imu } => packets.stats().sent + imu.stats().sent,
            Sensors::Livox(_) => 0,
        };
        sensors + self.encoder.stats().sent + self.truth.stats().sent
    }

    fn dropped(&self) -> u64 {
        let sensors = match &self.sensors {
            Sensors::Bus { packets, imu } => packets.stats().dropped + imu.stats().dropped,
            Sensors::Livox(_) => 0,
        };
        sensors + self.encoder.stats().dropped + self.truth.stats().dropped
    }
}

/// Waits (up to 10 s) for a subscriber of `sensor/lidar` and gives it a moment to connect,
/// so that the flight's first scans are not published into the void.
fn wait_for_ingest(bus: &Bus, packets: &Publisher<LidarPacket>) {
    let deadline = monotonic_ns() + 10_000_000_000;
    while packets.subscriber_count() == 0
        && monotonic_ns() < deadline
        && !bus.termination_requested()
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    if packets.subscriber_count() == 0 {
        tracing::warn!("sim: nobody subscribes to sensor/lidar; flying anyway");
        return;
    }
    packets.wake_subscribers();
    std::thread::sleep(Duration::from_millis(300));
}

/// Waits (up to 10 s) for `aeos service livox` to configure the emulated sensor, as it does
/// at start: then its sockets are open and the flight's first datagrams reach it.
fn wait_for_driver(bus: &Bus, emulator: &mut Mid360Emulator) -> anyhow::Result<()> {
    let deadline = monotonic_ns() + 10_000_000_000;
    while emulator.commands_answered() == 0
        && monotonic_ns() < deadline
        && !bus.termination_requested()
    {
        emulator.serve_commands()?;
        std::thread::sleep(Duration::from_millis(10));
    }
    if emulator.commands_answered() == 0 {
        tracing::warn!("sim: no configuration command from a Livox driver in 10 s; sending anyway");
    }
    Ok(())
}
