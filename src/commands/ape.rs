//! `aeos ape`: absolute pose error of an estimated TUM trajectory against a reference, the
//! way `evo_ape tum REF EST` computes it (see `aeos_bench::ape`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use aeos_bench::ape::{ape, read_tum_as_evo, Alignment, ApeError, ApeResult};
use aeos_sim::motion::TumSample;
use anyhow::{bail, Context};
use clap::ValueEnum;

#[derive(Debug, clap::Args)]
pub struct ApeArgs {
    /// Reference trajectory, TUM format (t x y z qx qy qz qw).
    #[arg(long = "ref", value_name = "REF.tum")]
    reference: PathBuf,
    /// Estimated trajectory, TUM format.
    #[arg(long = "est", value_name = "EST.tum")]
    estimate: PathBuf,
    /// Alignment of the estimate to the reference: se3 = `evo_ape -a`,
    /// sim3 = `evo_ape -a --correct_scale`, none = evo's default.
    #[arg(long, value_enum, default_value_t = AlignArg::None)]
    align: AlignArg,
    /// Largest time difference (s) of an associated pose pair (evo's --t_max_diff).
    #[arg(long, default_value_t = 0.01, value_name = "S")]
    t_max_diff: f64,
    /// Added to the estimate's stamps for the association (evo's --t_offset).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "S",
        allow_negative_numbers = true
    )]
    t_offset: f64,
    /// Also write the result as JSON here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum AlignArg {
    None,
    Se3,
    Sim3,
}

impl From<AlignArg> for Alignment {
    fn from(a: AlignArg) -> Self {
        match a {
            AlignArg::None => Alignment::None,
            AlignArg::Se3 => Alignment::Se3,
            AlignArg::Sim3 => Alignment::Sim3,
        }
    }
}

#[derive(serde::Serialize)]
struct Report<'a> {
    reference: &'a Path,
    estimate: &'a Path,
    reference_poses: usize,
    estimate_poses: usize,
    t_max_diff_s: f64,
    t_offset_s: f64,
    unit: &'static str,
    #[serde(flatten)]
    result: &'a ApeResult,
}

/// Reads a TUM file; stamps that do not increase are kept (as evo does) with a warning.
fn read(path: &Path) -> anyhow::Result<Vec<TumSample>> {
    const SHOWN: usize = 3;
    let (samples, non_increasing) = read_tum_as_evo(path)?;
    for s in non_increasing.iter().take(SHOWN) {
        eprintln!(
            "warning: {}:{}: time {} s is not after the previous sample's {} s; kept, as evo does",
            path.display(),
            s.line,
            s.time_s,
            s.previous_s
        );
    }
    if non_increasing.len() > SHOWN {
        eprintln!(
            "warning: {}: ... and {} more stamps that are not after the previous one",
            path.display(),
            non_increasing.len() - SHOWN
        );
    }
    if samples.is_empty() {
        bail!("{}: no poses (no data line)", path.display());
    }
    Ok(samples)
}

pub fn run(args: ApeArgs) -> anyhow::Result<ExitCode> {
    if !(args.t_max_diff.is_finite() && args.t_max_diff >= 0.0) {
        bail!(
            "--t-max-diff must be a non-negative number of seconds, got {}",
            args.t_max_diff
        );
    }
    if !args.t_offset.is_finite() {
        bail!("--t-offset must be finite, got {}", args.t_offset);
    }
    let reference = read(&args.reference)?;
    let estimate = read(&args.estimate)?;
    let alignment = Alignment::from(args.align);
    let (r, e) = (args.reference.display(), args.estimate.display());
    let result = match ape(
        &reference,
        &estimate,
        alignment,
        args.t_max_diff,
        args.t_offset,
    ) {
        Ok(result) => result,
        Err(ApeError::NoPairs {
            max_diff_s,
            offset_s,
            reference_span: (r0, r1),
            estimate_span: (e0, e1),
        }) => {
            let offset = if offset_s == 0.0 {
                String::new()
            } else {
                format!(" with --t-offset {offset_s}")
            };
            bail!(
                "no pose pairs within {max_diff_s} s{offset}: {r} spans {r0:.6}..{r1:.6} s, \
                 {e} spans {e0:.6}..{e1:.6} s"
            );
        }
        Err(err) => {
            return Err(err).with_context(|| format!("APE of {e} against {r} ({alignment})"));
        }
    };

    println!("APE w.r.t. translation part (m), {}", alignment.describe());
    println!("reference  {r} ({} poses)", reference.len());
    println!("estimate   {e} ({} poses)", estimate.len());
    println!("alignment  {alignment}");
    if alignment == Alignment::Sim3 {
        println!("scale      {:.6}", result.scale);
    }
    println!(
        "pairs      {} (t_max_diff {} s, t_offset {} s)",
        result.pairs, args.t_max_diff, args.t_offset
    );
    for (name, value) in [
        ("rmse", result.rmse),
        ("mean", result.mean),
        ("median", result.median),
        ("std", result.std),
        ("min", result.min),
        ("max", result.max),
        ("sse", result.sse),
    ] {
        println!("{name:<10} {value:.6}");
    }

    if let Some(path) = &args.json {
        let report = Report {
            reference: &args.reference,
            estimate: &args.estimate,
            reference_poses: reference.len(),
            estimate_poses: estimate.len(),
            t_max_diff_s: args.t_max_diff,
            t_offset_s: args.t_offset,
            unit: "m",
            result: &result,
        };
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
