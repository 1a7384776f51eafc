//! `aeos bag-info` and `aeos bag-tum`: what a ROS 2 bag holds, and an Odometry topic of it
//! as a TUM trajectory (what `evo_traj bag2 ... --save_as_tum` writes).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use aeos_replay::ros2::{odometry_poses, Bag};
use anyhow::Context;
use clap::Args;

#[derive(Debug, Args)]
pub struct BagInfoArgs {
    /// A ROS 2 bag: its directory (with metadata.yaml) or one MCAP file.
    pub bag: PathBuf,
}

pub fn info(args: BagInfoArgs) -> anyhow::Result<ExitCode> {
    let bag = Bag::open(&args.bag)?;
    println!("{:<32} {:<44} {:>9}", "topic", "type", "messages");
    for t in bag.topics()? {
        let count = t.messages.map_or("?".to_string(), |n| n.to_string());
        println!("{:<32} {:<44} {count:>9}", t.name, t.msgtype);
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Debug, Args)]
pub struct BagTumArgs {
    /// A ROS 2 bag: its directory (with metadata.yaml) or one MCAP file.
    pub bag: PathBuf,
    /// The nav_msgs/msg/Odometry topic, e.g. /odom.
    pub topic: String,
    /// The TUM file to write (t x y z qx qy qz qw, t in s from the header stamps).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn tum(args: BagTumArgs) -> anyhow::Result<ExitCode> {
    let bag = Bag::open(&args.bag)?;
    let (poses, ended_by) = odometry_poses(&bag, &args.topic)?;
    crate::out_dir::prepare_file(&args.out, "--out")?;
    let file = std::fs::File::create(&args.out)
        .with_context(|| format!("--out {}", args.out.display()))?;
    let mut out = std::io::BufWriter::new(file);
    writeln!(out, "# timestamp tx ty tz qx qy qz qw")?;
    for p in &poses {
        let seconds = p.time_ns / 1_000_000_000;
        let nanos = p.time_ns % 1_000_000_000;
        let [x, y, z] = p.position;
        let [qx, qy, qz, qw] = p.orientation;
        writeln!(out, "{seconds}.{nanos:09} {x} {y} {z} {qx} {qy} {qz} {qw}")?;
    }
    out.flush()?;
    println!(
        "{} poses of {} in {}",
        poses.len(),
        args.topic,
        args.out.display()
    );
    if let Some(e) = ended_by {
        println!("the bag ended early: {e}; the poses before it are written");
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
