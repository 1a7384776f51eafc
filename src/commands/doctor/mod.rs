//! `aeos doctor`: checks what an onboard deployment needs, and says how to fix what is
//! missing. Each check is one function in [`checks`]; this file runs and prints them.

mod checks;
mod network;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::onboard_config::OnboardConfig;

#[derive(Debug, Args)]
pub struct DoctorArgs {
    /// Onboard configuration to check against (default: config/onboard.toml if present).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// How a check came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verdict {
    Ok,
    /// Works, but not as well as it should (or cannot be checked here).
    Warn,
    /// A deployment would fail or lose data.
    Fail,
}

/// One check's result: what was found and, unless it is fine, how to fix it.
#[derive(Debug, Clone)]
pub struct Finding {
    pub verdict: Verdict,
    pub what: &'static str,
    pub found: String,
    pub fix: Option<String>,
}

impl Finding {
    pub fn ok(what: &'static str, found: impl Into<String>) -> Self {
        Self {
            verdict: Verdict::Ok,
            what,
            found: found.into(),
            fix: None,
        }
    }

    pub fn warn(what: &'static str, found: impl Into<String>, fix: impl Into<String>) -> Self {
        Self {
            verdict: Verdict::Warn,
            what,
            found: found.into(),
            fix: Some(fix.into()),
        }
    }

    pub fn fail(what: &'static str, found: impl Into<String>, fix: impl Into<String>) -> Self {
        Self {
            verdict: Verdict::Fail,
            what,
            found: found.into(),
            fix: Some(fix.into()),
        }
    }
}

pub fn run(args: DoctorArgs) -> anyhow::Result<ExitCode> {
    let (config, path) = OnboardConfig::load_or_default(args.config.as_deref())?;
    match &path {
        Some(path) => println!("checking against {}", path.display()),
        None => println!("checking against the built-in defaults (no config/onboard.toml)"),
    }
    let findings = checks::all(&config);
    for finding in &findings {
        let mark = match finding.verdict {
            Verdict::Ok => "ok  ",
            Verdict::Warn => "WARN",
            Verdict::Fail => "FAIL",
        };
        println!("{mark} {:<22} {}", finding.what, finding.found);
        if let Some(fix) = &finding.fix {
            println!("     {:<22} fix: {fix}", "");
        }
    }
    let worst = findings
        .iter()
        .map(|f| f.verdict)
        .max()
        .unwrap_or(Verdict::Ok);
    let (fails, warns) = (
        findings
            .iter()
            .filter(|f| f.verdict == Verdict::Fail)
            .count(),
        findings
            .iter()
            .filter(|f| f.verdict == Verdict::Warn)
            .count(),
    );
    println!(
        "{} checks: {fails} failed, {warns} warnings",
        findings.len()
    );
    Ok(if worst == Verdict::Fail {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
