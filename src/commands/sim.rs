use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use aeos_replay::{FlightWriter, MessageBuf, WriterOptions};
use aeos_sim::import::{read_map, voxel_downsample, write_ply};
use aeos_sim::lidar::SensorKind;
use aeos_sim::motion::{follow_speed_profile, read_tum, Trajectory};
use aeos_sim::open_loop::OpenLoopPolicy;
use aeos_sim::scene::{Scene, SceneKind};
use aeos_sim::{Sim, SimConfig, SimRng};
use aeos_types::{GroundTruth, MessageKind};
use anyhow::Context;
use clap::{Args, Subcommand};
use glam::DVec3;
use indicatif::{ProgressBar, ProgressStyle};

/// Flights start at this sensor time, so that no time is near zero.
pub const START_NS: u64 = 1_000_000_000_000;

#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// The scenes the simulator generates, with their flights.
    Scenes,
    /// Write a scene's surfaces as a point cloud (binary PLY).
    Export {
        #[arg(long)]
        scene: String,
        #[arg(long)]
        out: PathBuf,
        /// Mean distance between points on a surface (m).
        #[arg(long, default_value_t = 0.2)]
        spacing: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Pictures of scenes: from above with the flight path, and one scan coloured by time.
    Pictures {
        /// One scene (default: all eight).
        #[arg(long)]
        scene: Option<String>,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Points, extent and median point of a real map (PCD, PLY, LAS/LAZ), to plan a flight in it.
    MapInfo { map: PathBuf },
    /// Fly a scene with an open-loop rotor policy and write the sensor log with ground truth.
    Record(RecordArgs),
}

#[derive(Debug, Args)]
pub struct RecordArgs {
    #[command(flatten)]
    pub flight: FlightArgs,
    /// fixed-slow (1 rad/s), fixed-fast (8 rad/s) or random.
    #[arg(long, default_value = "fixed-fast")]
    pub policy: String,
    /// Seconds of flight (default: the whole trajectory).
    #[arg(long)]
    pub duration: Option<f64>,
    #[arg(long)]
    pub out: PathBuf,
    /// Cast scans with rayon on all cores.
    #[arg(long)]
    pub parallel: bool,
}

/// Where to fly and with which sensor.
#[derive(Debug, Clone, Args)]
pub struct FlightArgs {
    /// A generated scene (see `aeos sim scenes`).
    #[arg(long, conflicts_with = "map")]
    pub scene: Option<String>,
    /// A real map (PCD, PLY, LAS/LAZ) to fly through instead, with --trajectory.
    #[arg(long, requires = "trajectory")]
    pub map: Option<PathBuf>,
    /// A TUM trajectory (t x y z qx qy qz qw) for --map.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// A logged flight (TUM) whose speed over time is flown along the scene's path, e.g. a
    /// real UAV's in ../shared/data/trajectories/ctu_*.txt.
    #[arg(long, conflicts_with = "map")]
    pub motion: Option<PathBuf>,
    /// mid360-tilted or narrow70.
    #[arg(long, default_value = "mid360-tilted")]
    pub sensor: String,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl FlightArgs {
    pub fn sensor(&self) -> anyhow::Result<SensorKind> {
        SensorKind::from_name(&self.sensor).with_context(|| {
            format!(
                "unknown sensor {:?} (known: mid360-tilted, narrow70)",
                self.sensor
            )
        })
    }

    /// The scene and the trajectory to fly.
    pub fn load(&self) -> anyhow::Result<(Arc<Scene>, Trajectory)> {
        match (&self.scene, &self.map, &self.trajectory) {
            (_, Some(map), Some(trajectory)) => load_map_flight(map, trajectory),
            (name, None, _) => {
                let name = name.as_deref().unwrap_or("road-tunnel");
                let scene = Scene::by_name(name, self.seed)?;
                let trajectory = match &self.motion {
                    None => Trajectory::along_path(&scene.path, scene.speed, 1.0, START_NS)
                        .with_context(|| format!("cannot plan a flight through {name}"))?,
                    Some(log) => {
                        let logged = Trajectory::from_tum(&read_tum(log)?).with_context(|| {
                            format!("cannot read the motion of {}", log.display())
                        })?;
                        follow_speed_profile(&logged, &scene.path, START_NS, 0.5).with_context(
                            || format!("cannot fly {name} with the motion of {}", log.display()),
                        )?
                    }
                };
                Ok((Arc::new(scene), trajectory))
            }
            (_, Some(_), None) => anyhow::bail!("--map needs --trajectory"),
        }
    }
}

fn load_map_flight(map: &Path, trajectory: &Path) -> anyhow::Result<(Arc<Scene>, Trajectory)> {
    let points = read_map(map)?;
    let samples = read_tum(trajectory)?;
    let flight = Trajectory::from_tum(&samples)
        .with_context(|| format!("cannot fly the trajectory {}", trajectory.display()))?;
    let mut map_points = points;
    map_points.points = voxel_downsample(&map_points.points, 0.1);
    let path: Vec<DVec3> = samples.iter().map(|s| s.position).collect();
    let seconds = (flight.end_ns() - flight.start_ns()) as f64 * 1e-9;
    let speed = (flight.length_m() / seconds.max(1e-3)).max(0.1);
    let name = map
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let scene = Scene::from_point_map(&name, &map_points, path, speed)?;
    Ok((Arc::new(scene), flight))
}

pub fn run(command: SimCommand) -> anyhow::Result<ExitCode> {
    match command {
        SimCommand::Scenes => {
            println!(
                "{:<18} {:>9} {:>8} {:>8}  {}",
                "scene", "length m", "speed", "time s", "what"
            );
            for kind in SceneKind::ALL {
                let (length, speed) = kind.paper_flight();
                println!(
                    "{:<18} {length:>9.0} {speed:>8.2} {:>8.0}  {}",
                    kind.name(),
                    length / speed,
                    kind.description()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        SimCommand::Export {
            scene,
            out,
            spacing,
            seed,
        } => {
            if !(spacing > 0.0 && spacing.is_finite()) {
                anyhow::bail!("--spacing must be positive, got {spacing}");
            }
            let scene = Scene::by_name(&scene, seed)?;
            let points = scene.sample_points(spacing, seed);
            write_ply(&out, &points)?;
            println!(
                "wrote {} points of {} to {}",
                points.len(),
                scene.name,
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        SimCommand::Pictures { scene, out, seed } => {
            std::fs::create_dir_all(&out)
                .with_context(|| format!("cannot create {}", out.display()))?;
            let kinds = scene_kinds(scene.as_slice())?;
            for kind in kinds {
                pictures(kind, seed, &out)?;
            }
            Ok(ExitCode::SUCCESS)
        }
        SimCommand::Record(args) => record(args),
        SimCommand::MapInfo { map } => {
            let points = read_map(&map)?.points;
            let median = |axis: usize| {
                let mut v: Vec<f64> = points.iter().map(|p| p.to_array()[axis]).collect();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            let (min, max) = points.iter().fold(
                (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |(lo, hi), p| (lo.min(*p), hi.max(*p)),
            );
            println!("{}: {} points", map.display(), points.len());
            println!("min    {:.3} {:.3} {:.3}", min.x, min.y, min.z);
            println!("max    {:.3} {:.3} {:.3}", max.x, max.y, max.z);
            println!("median {:.3} {:.3} {:.3}", median(0), median(1), median(2));
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn pictures(kind: SceneKind, seed: u64, out: &Path) -> anyhow::Result<()> {
    let scene = Arc::new(Scene::generate(kind, seed)?);
    let top = out.join(format!("{}-top.png", kind.name()));
    crate::plots::scene_views::top_view(&scene, &top)?;
    let trajectory = Trajectory::along_path(&scene.path, scene.speed, 1.0, START_NS)?;
    let config = SimConfig {
        initial_rotor_speed: 8.0,
        ..SimConfig::default()
    };
    let sensor = config.sensor.name();
    let mut sim = Sim::new(scene.clone(), trajectory, config)?;
    let mut frame = sim.new_frame();
    // Let the rotor spin up, then draw one scan.
    for _ in 0..30 {
        sim.step(Some(8.0), &mut frame)?;
    }
    let start = sim.time_ns();
    sim.step(Some(8.0), &mut frame)?;
    let period = (frame.end_ns - start) as f64;
    let mut points = Vec::new();
    let mut track = Vec::new();
    for packet in frame.packets() {
        for p in packet.points() {
            if p.x == 0.0 && p.y == 0.0 && p.z == 0.0 {
                continue;
            }
            let t = packet.time_ns + p.offset_ns as u64;
            let world_from_lidar = sim
                .trajectory()
                .pose_at(t)
                .compose(&sim.model().body_from_lidar(sim.rotor_angle_at(t)));
            let world =
                world_from_lidar.transform_point(DVec3::new(p.x as f64, p.y as f64, p.z as f64));
            points.push((world, (t - start) as f64 / period));
        }
        track.push(sim.trajectory().pose_at(packet.time_ns).translation);
    }
    let scan = out.join(format!("{}-scan.png", kind.name()));
    let labels = crate::plots::scene_views::ScanLabels {
        scene: kind.name(),
        sensor,
        rotor_speed_rad_s: 8.0,
        period_ms: period * 1e-6,
    };
    crate::plots::scene_views::scan_view(&points, &track, &labels, &scan)?;
    println!(
        "{}: {} and {} ({} points in the scan)",
        kind.name(),
        top.display(),
        scan.display(),
        points.len()
    );
    Ok(())
}

fn record(args: RecordArgs) -> anyhow::Result<ExitCode> {
    let sensor = args.flight.sensor()?;
    let policy = OpenLoopPolicy::from_name(&args.policy, 10.0).with_context(|| {
        format!(
            "unknown open-loop policy {:?} (known: fixed-slow, fixed-fast, random)",
            args.policy
        )
    })?;
    let (scene, trajectory) = args.flight.load()?;
    let config = SimConfig {
        sensor,
        seed: args.flight.seed,
        parallel: args.parallel,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(scene.clone(), trajectory, config)?;
    let total_s = (sim.trajectory().end_ns() - sim.trajectory().start_ns()) as f64 * 1e-9;
    let duration = args.duration.unwrap_or(total_s).min(total_s);
    if !(duration > 0.0) {
        anyhow::bail!("--duration must be positive, got {duration}");
    }
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))?;
    }
    let mut writer = FlightWriter::create(&args.out, WriterOptions::default())?;
    let mut frame = sim.new_frame();
    let mut buf = MessageBuf::new(MessageKind::LidarPacket);
    let mut rng = SimRng::new(args.flight.seed).fork(99);
    let end_ns = sim.trajectory().start_ns() + (duration * 1e9) as u64;
    let bar = ProgressBar::new((duration * 10.0).round() as u64);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:30}] {pos}/{len} scans ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(format!("{} {}", scene.name, policy.name()));
    let mut scans = 0u64;
    while sim.time_ns() < end_ns {
        let command = policy.command(&mut rng);
        if !sim.step(Some(command), &mut frame)? {
            break;
        }
        write_frame(&mut writer, &mut buf, &frame)?;
        scans += 1;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let messages = writer.finish()?;
    println!(
        "flew {} for {:.1} s with {} ({}): {scans} scans, {messages} messages in {}",
        scene.name,
        scans as f64 / 10.0,
        policy.name(),
        sensor.name(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Logs one frame: packets, IMU, encoder (by time) and the ground truth at its end.
pub fn write_frame(
    writer: &mut FlightWriter,
    buf: &mut MessageBuf,
    frame: &aeos_sim::SensorFrame,
) -> anyhow::Result<()> {
    for m in &frame.imu {
        buf.fill(MessageKind::RawImu, bytemuck::bytes_of(m));
        writer.write(buf, 0)?;
    }
    for m in &frame.encoder {
        buf.fill(MessageKind::RawEncoder, bytemuck::bytes_of(m));
        writer.write(buf, 0)?;
    }
    for packet in frame.packets() {
        buf.fill(
            MessageKind::LidarPacket,
            &bytemuck::bytes_of(packet)[..aeos_types::Message::used_len(packet)],
        );
        writer.write(buf, 0)?;
    }
    buf.fill(MessageKind::GroundTruth, &[]);
    if let Some(truth) = buf.view_mut::<GroundTruth>() {
        fill_ground_truth(truth, frame);
    }
    writer.write(buf, 0)?;
    Ok(())
}

pub fn fill_ground_truth(truth: &mut GroundTruth, frame: &aeos_sim::SensorFrame) {
    truth.trace.origin_time_ns = frame.end_ns;
    truth.trace.seq = frame.end_ns / 100_000_000;
    truth.time_ns = frame.end_ns;
    truth.position = frame.ground_truth.translation.to_array();
    truth.orientation = frame.ground_truth.rotation.to_array();
    truth.velocity = frame.velocity.to_array();
    truth.rotor_angle = frame.rotor_angle;
    truth.rotor_speed = frame.rotor_speed;
}

/// Scenes by name (all eight when `names` is empty); an unknown name lists the known ones.
pub fn scene_kinds(names: &[String]) -> anyhow::Result<Vec<SceneKind>> {
    if names.is_empty() {
        return Ok(SceneKind::ALL.to_vec());
    }
    names
        .iter()
        .map(|name| {
            SceneKind::from_name(name).with_context(|| {
                let known: Vec<&str> = SceneKind::ALL.iter().map(|k| k.name()).collect();
                format!("unknown scene {name:?}; known: {}", known.join(", "))
            })
        })
        .collect()
}
