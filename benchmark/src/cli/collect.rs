//! `omrl collect FAMILY --out DIR …`.

use std::path::PathBuf;

use clap::Args;

use crate::collect::{CollectOptions, collect, parse_tasks};
use crate::profile::Profile;

/// Arguments of `omrl collect`.
#[derive(Debug, Args)]
pub struct CollectArgs {
    /// Task family (see `omrl envs`), e.g. point-robot.
    pub family: String,
    /// Store directory (created if missing; resumed if it holds this run's store).
    #[arg(long)]
    pub out: PathBuf,
    /// Profile: paper (the reference's values), fast and faithful (laptop-sized; the same
    /// datasets), ci (seconds), or a path to a TOML file.
    #[arg(long, default_value = "paper")]
    pub profile: String,
    /// Tasks to collect: all, train, test, or indices/ranges like 0-3,7.
    #[arg(long, default_value = "all")]
    pub tasks: String,
    /// Tasks trained in parallel (each also uses the machine's cores for its matrix products).
    #[arg(long, default_value_t = 1, value_parser = super::jobs_flag)]
    pub jobs: usize,
    /// Run seed: every task's RNG streams derive from it (and the task index).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `omrl collect`.
pub fn run(a: CollectArgs) -> anyhow::Result<()> {
    let family = omrl_sim::family_by_name(&a.family)?;
    let profile = Profile::load(&a.profile)?;
    let opts = CollectOptions {
        family: a.family.clone(),
        out: a.out.clone(),
        profile_name: a.profile.clone(),
        config: profile.collect_for(&a.family)?.clone(),
        tasks: Some(parse_tasks(&a.tasks, family.as_ref())?),
        jobs: a.jobs,
        seed: a.seed,
        progress: !a.quiet,
    };
    let report = collect(&opts)?;
    eprintln!(
        "{}: collected {} task(s), {} already done, in {:.1} s → {}",
        a.family,
        report.collected.len(),
        report.skipped.len(),
        report.wall.as_secs_f64(),
        a.out.display()
    );
    Ok(())
}
