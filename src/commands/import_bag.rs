//! `aeos import-bag`: a ROS 2 bag (MCAP storage, CDR) into the project's flight format, so
//! that `aeos replay`, `aeos lio` and `aeos bench latency` run on a real flight.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use aeos_replay::ros2::{
    import_bag, AccelUnitChoice, Bag, ImportReport, PointTime, StampedPose, TopicMapping,
};
use aeos_types::SensorModel;
use anyhow::Context;
use clap::Args;

#[derive(Debug, Clone, Default, Args)]
pub struct BagMappingArgs {
    /// A YAML file mapping the bag's topics (keys: lidar, imu, rotor, rotor_joint, truth,
    /// point_time, point_time_field, imu_accel_unit, fixed_rotor_angle_rad); flags override it.
    #[arg(long)]
    pub topics: Option<PathBuf>,
    /// The LiDAR topic (PointCloud2 or livox_ros_driver2 CustomMsg; default: the only one).
    #[arg(long)]
    pub lidar_topic: Option<String>,
    /// The IMU topic (sensor_msgs/Imu; default: the only one, or /livox/imu).
    #[arg(long)]
    pub imu_topic: Option<String>,
    /// The rotor's JointState topic (default: the only one; none: a LiDAR fixed to the body).
    #[arg(long)]
    pub rotor_topic: Option<String>,
    /// The rotor's joint name in that JointState (default: its only joint).
    #[arg(long)]
    pub rotor_joint: Option<String>,
    /// A nav_msgs/Odometry topic that is the ground truth (default: /ground_truth if present).
    #[arg(long)]
    pub truth_topic: Option<String>,
    /// A TUM file (t x y z qx qy qz qw) as the ground truth, in place of a truth topic.
    #[arg(long)]
    pub truth_tum: Option<PathBuf>,
    /// How the point-time field gives a point's time: offset-ns, offset-us, offset-s,
    /// absolute-ns, absolute-s, or stamp (no field; every point at the header stamp).
    /// Default: by the field's name (timestamp, t, offset_time, time).
    #[arg(long)]
    pub point_time: Option<String>,
    /// The point-time field, when it has another name.
    #[arg(long)]
    pub point_time_field: Option<String>,
    /// The IMU's acceleration unit: auto (by the first sample), g or m/s2.
    #[arg(long)]
    pub imu_accel_unit: Option<String>,
    /// A sensor preset (mid360-tilted, narrow70) for the imported flight (default mid360-tilted).
    #[arg(long)]
    pub sensor: Option<String>,
    /// A sensor model as TOML (name, ranges, field of view, mounting) in place of a preset:
    /// your drone's calibration.
    #[arg(long, conflicts_with = "sensor")]
    pub sensor_model: Option<PathBuf>,
}

impl BagMappingArgs {
    pub fn mapping(&self) -> anyhow::Result<TopicMapping> {
        let mut mapping = match &self.topics {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("--topics {}", path.display()))?;
                TopicMapping::from_yaml(path, &text)?
            }
            None => TopicMapping::default(),
        };
        let set = |slot: &mut Option<String>, flag: &Option<String>| {
            if flag.is_some() {
                slot.clone_from(flag);
            }
        };
        set(&mut mapping.lidar, &self.lidar_topic);
        set(&mut mapping.imu, &self.imu_topic);
        set(&mut mapping.rotor, &self.rotor_topic);
        set(&mut mapping.rotor_joint, &self.rotor_joint);
        set(&mut mapping.truth, &self.truth_topic);
        set(&mut mapping.point_time_field, &self.point_time_field);
        if let Some(path) = &self.truth_tum {
            let samples = aeos_sim::motion::read_tum(path)
                .with_context(|| format!("--truth-tum {}", path.display()))?;
            mapping.truth_poses = samples
                .iter()
                .map(|s| StampedPose {
                    time_ns: (s.time_s * 1e9).round().max(0.0) as u64,
                    position: s.position.to_array(),
                    orientation: s.orientation.to_array(),
                })
                .collect();
            if mapping.truth_poses.is_empty() {
                anyhow::bail!("--truth-tum {}: no poses", path.display());
            }
        }
        if let Some(name) = &self.point_time {
            mapping.point_time = Some(PointTime::parse(name).with_context(|| {
                format!("--point-time {name:?} is not one of {}", PointTime::NAMES)
            })?);
        }
        if let Some(name) = &self.imu_accel_unit {
            mapping.imu_accel_unit =
                Some(AccelUnitChoice::parse(name).with_context(|| {
                    format!("--imu-accel-unit {name:?} is not auto, g or m/s2")
                })?);
        }
        Ok(mapping)
    }

    pub fn sensor_model(&self) -> anyhow::Result<SensorModel> {
        if let Some(path) = &self.sensor_model {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("--sensor-model {}", path.display()))?;
            let model: SensorModel = toml::from_str(&text)
                .with_context(|| format!("--sensor-model {}", path.display()))?;
            model
                .validate()
                .with_context(|| format!("--sensor-model {}", path.display()))?;
            return Ok(model);
        }
        let name = self.sensor.as_deref().unwrap_or("mid360-tilted");
        SensorModel::preset(name).context("--sensor")
    }
}

#[derive(Debug, Args)]
pub struct ImportBagArgs {
    /// A ROS 2 bag: its directory (with metadata.yaml) or one MCAP file.
    pub bag: PathBuf,
    /// The flight log to write.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub mapping: BagMappingArgs,
}

pub fn run(args: ImportBagArgs) -> anyhow::Result<ExitCode> {
    crate::out_dir::prepare_file(&args.out, "--out")?;
    let report = import(&args.bag, &args.mapping, &args.out)?;
    print_report(&args.bag, &args.out, &report);
    Ok(if report.ended_by.is_some() {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    })
}

pub fn import(bag: &Path, mapping: &BagMappingArgs, out: &Path) -> anyhow::Result<ImportReport> {
    let opened = Bag::open(bag)?;
    let sensor = mapping.sensor_model()?;
    let started = std::time::Instant::now();
    let report = import_bag(&opened, &mapping.mapping()?, &sensor, out)?;
    let seconds = started.elapsed().as_secs_f64();
    let span = report.last_ns.saturating_sub(report.first_ns) as f64 * 1e-9;
    tracing::info!(
        "imported {:.1} s of flight in {seconds:.2} s ({:.0}x real time)",
        span,
        span / seconds.max(1e-9)
    );
    Ok(report)
}

fn print_report(bag: &Path, out: &Path, r: &ImportReport) {
    println!("{} -> {}", bag.display(), out.display());
    println!(
        "  lidar  {:<24} {} messages -> {} packets, {} points",
        r.lidar_topic, r.lidar_messages, r.packets, r.points
    );
    println!("  imu    {:<24} {} samples", r.imu_topic, r.imu);
    match &r.rotor_topic {
        Some(t) => println!("  rotor  {t:<24} {} samples", r.encoder),
        None => println!(
            "  rotor  (none: a fixed LiDAR)      {} samples at a constant angle",
            r.encoder
        ),
    }
    match &r.truth_topic {
        Some(t) => println!("  truth  {t:<24} {} poses", r.truth),
        None if r.truth > 0 => println!("  truth  (--truth-tum)             {} poses", r.truth),
        None => {}
    }
    println!("  other topics: {} messages not imported", r.other_messages);
    for (kind, (count, first)) in &r.problems {
        println!("  skipped: {count} x {kind}; the first: {first}");
    }
    if let Some(e) = &r.ended_by {
        println!("  the bag ended early: {e}; everything before it is imported");
    }
}
