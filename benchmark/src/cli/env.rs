//! `omrl env rollout FAMILY --task K`: a seeded random-action trajectory for inspection.

use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;
use omrl_sim::locomotion::speed::{rollout, write_csv};

use crate::atomic::write_atomic;

/// `omrl env …` subcommands.
#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// One episode of seeded uniform random actions as CSV (t, obs…, action…, reward, flags).
    Rollout {
        /// Task family (see `omrl envs`).
        family: String,
        /// Task index.
        #[arg(long, default_value_t = 0)]
        task: usize,
        /// Seed of the reset noise and the actions.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// At most this many steps (default: until the episode ends).
        #[arg(long, value_parser = super::steps_flag)]
        steps: Option<usize>,
        /// Write the CSV here instead of stdout.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
}

/// Runs an `omrl env` subcommand.
pub fn run(cmd: EnvCommand) -> anyhow::Result<()> {
    match cmd {
        EnvCommand::Rollout { family, task, seed, steps, csv } => {
            let fam = omrl_sim::family_by_name(&family)?;
            anyhow::ensure!(
                task < fam.num_tasks(),
                "--task {task}: {family} has tasks 0..{}",
                fam.num_tasks() - 1
            );
            let rows = rollout(fam.as_ref(), task, seed, steps);
            let mut bytes = Vec::new();
            write_csv(&rows, &mut bytes)?;
            match csv {
                Some(path) => {
                    write_atomic(&path, &bytes).with_context(|| format!("writing {}", path.display()))?
                }
                None => print!("{}", String::from_utf8_lossy(&bytes)),
            }
            Ok(())
        }
    }
}
