use std::path::PathBuf;
use std::process::ExitCode;

use aeos_bus::BusConfig;
use clap::Args;

use crate::onboard_config::OnboardConfig;

#[derive(Debug, Args)]
pub struct UpArgs {
    /// Onboard configuration (default: config/onboard.toml if present, else built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn run(args: UpArgs) -> anyhow::Result<ExitCode> {
    let (config, path) = OnboardConfig::load_or_default(args.config.as_deref())?;
    crate::supervisor::run(&config, path.as_deref(), BusConfig::from_env())
}
