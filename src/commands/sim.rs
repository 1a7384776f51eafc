use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use aeos_replay::{FlightWriter, MessageBuf, WriterOptions};
use aeos_sim::import::{read_map, write_ply};
use aeos_sim::motion::Trajectory;
use aeos_sim::open_loop::OpenLoopPolicy;
use aeos_sim::scene::{Scene, SceneKind};
use aeos_sim::{FlightPlan, Sim, SimConfig, SimRng, START_NS};
use aeos_types::{GroundTruth, MessageKind, SensorModel, SensorSettings};
use anyhow::Context;
use clap::{Args, Subcommand};
use glam::DVec3;
use indicatif::{ProgressBar, ProgressStyle};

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
    /// fixed-slow (1 rad/s), fixed-fast (8 rad/s), random, or still (0 rad/s: a LiDAR fixed
    /// to the body).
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
    /// A real map (PCD, PLY, LAS/LAZ) to fly through instead: along --trajectory, or
    /// without one along a path planned through its free space.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// A TUM trajectory (t x y z qx qy qz qw) for --map.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// A logged flight (TUM) whose speed over time is flown along the scene's path, e.g. a
    /// real UAV's in ../shared/data/trajectories/ctu_*.txt.
    #[arg(long, conflicts_with = "map")]
    pub motion: Option<PathBuf>,
    /// Fly the scene's path as a pilot would: speed changes every few seconds, hovers,
    /// the nose looking around (the pilot's choices drawn from --seed).
    #[arg(long, conflicts_with_all = ["trajectory", "motion"])]
    pub human_like: bool,
    /// mid360-tilted or narrow70 (default: the configuration's [sensor], else mid360-tilted).
    #[arg(long)]
    pub sensor: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl FlightArgs {
    /// The sensor to fly: the `--sensor` preset if given, else `configured`.
    pub fn sensor_model(&self, configured: &SensorSettings) -> anyhow::Result<SensorModel> {
        match &self.sensor {
            Some(name) => SensorModel::preset(name).context("--sensor"),
            None => configured.to_model().context("[sensor]"),
        }
    }

    /// What to fly.
    pub fn plan(&self) -> FlightPlan {
        FlightPlan {
            scene: self.scene.clone(),
            map: self.map.clone(),
            trajectory: self.trajectory.clone(),
            motion: self.motion.clone(),
            seed: self.seed,
            human_like: self.human_like,
        }
    }

    /// The scene and the trajectory to fly.
    pub fn load(&self) -> anyhow::Result<(Arc<Scene>, Trajectory)> {
        Ok(self.plan().load()?)
    }
}

pub fn run(command: SimCommand) -> anyhow::Result<ExitCode> {
    match command {
        SimCommand::Scenes => {
            println!(
                "{:<18} {:>9} {:>8} {:>8}  what",
                "scene", "length m", "speed", "time s"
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
            crate::out_dir::prepare(&out, "--out")?;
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
    let sensor = config.sensor.name.clone();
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
                .compose(&sim.model().mounting.body_from_lidar(sim.rotor_angle_at(t)));
            let world =
                world_from_lidar.transform_point(DVec3::new(p.x as f64, p.y as f64, p.z as f64));
            points.push((world, (t - start) as f64 / period));
        }
        track.push(sim.trajectory().pose_at(packet.time_ns).translation);
    }
    let scan = out.join(format!("{}-scan.png", kind.name()));
    let labels = crate::plots::scene_views::ScanLabels {
        scene: kind.name(),
        sensor: &sensor,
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

pub(crate) fn record(args: RecordArgs) -> anyhow::Result<ExitCode> {
    let sensor = args.flight.sensor_model(&SensorSettings::default())?;
    let policy = OpenLoopPolicy::from_name(&args.policy, 10.0).with_context(|| {
        format!(
            "unknown open-loop policy {:?} (known: fixed-slow, fixed-fast, random, still)",
            args.policy
        )
    })?;
    let (scene, trajectory) = args.flight.load()?;
    let config = SimConfig {
        sensor: sensor.clone(),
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
    crate::out_dir::prepare_file(&args.out, "--out")?;
    let options = WriterOptions {
        sensor: Some(sensor.clone()),
        ..WriterOptions::default()
    };
    let mut writer = FlightWriter::create(&args.out, options)?;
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
        sensor.name,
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
        frame.write_ground_truth(truth);
    }
    writer.write(buf, 0)?;
    Ok(())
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
