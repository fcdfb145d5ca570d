//! `omrl dataset inspect|verify|export`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;
use serde::Serialize;

use crate::atomic::write_atomic;
use crate::store::{CheckpointSummary, Store, npz};

/// `omrl dataset …` subcommands.
#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Per task and checkpoint: transitions, episodes, mean/min/max return (Markdown, or --json).
    Inspect {
        /// Store directory.
        dir: PathBuf,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
    /// Check the manifest and every task file (checksums, dimensions, flags); exit 1 on a problem.
    Verify {
        /// Store directory.
        dir: PathBuf,
    },
    /// Export every task as NumPy: OUT/task_NN.npz (np.load, no pickle needed).
    Export {
        /// Store directory.
        dir: PathBuf,
        /// Output directory for the .npz files.
        #[arg(long)]
        npz: PathBuf,
    },
}

#[derive(Serialize)]
struct TaskInspection {
    task: usize,
    split: &'static str,
    checkpoints: Vec<CheckpointSummary>,
}

/// Runs an `omrl dataset` subcommand.
pub fn run(cmd: DatasetCommand) -> anyhow::Result<()> {
    match cmd {
        DatasetCommand::Inspect { dir, json } => {
            let store = Store::open(&dir)?;
            let split = &store.manifest().split;
            let mut rows = Vec::new();
            for (task, data) in store.verify()? {
                let half = if split.test.contains(&task) { "test" } else { "train" };
                rows.push(TaskInspection { task, split: half, checkpoints: data.summaries() });
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
                return Ok(());
            }
            let m = store.manifest();
            println!(
                "# {} — {} task(s), profile `{}`, seed {}, omrl {} ({})\n",
                m.family,
                m.files.len(),
                m.generator.profile,
                m.generator.seed,
                m.omrl_version,
                m.git_revision
            );
            println!("| task | split | checkpoint | policy | transitions | episodes | mean return | min | max |");
            println!("|---|---|---|---|---|---|---|---|---|");
            for r in &rows {
                for c in &r.checkpoints {
                    let kind = if c.deterministic { "deterministic" } else { "stochastic" };
                    println!(
                        "| {} | {} | {} | {kind} | {} | {} | {:.3} | {:.3} | {:.3} |",
                        r.task, r.split, c.checkpoint, c.transitions, c.episodes, c.mean_return, c.min_return, c.max_return
                    );
                }
            }
            Ok(())
        }
        DatasetCommand::Verify { dir } => {
            let store = Store::open(&dir)?;
            let tasks = store.verify()?;
            let transitions: usize = tasks.iter().map(|(_, d)| d.len()).sum();
            let missing = store.manifest().task_params.len() - tasks.len();
            println!(
                "{}: OK — {} `{}` task file(s), {transitions} transitions, all checksums match{}",
                dir.display(),
                tasks.len(),
                store.manifest().family,
                if missing > 0 { format!(" ({missing} task(s) of the family not collected)") } else { String::new() }
            );
            Ok(())
        }
        DatasetCommand::Export { dir, npz: out } => {
            let store = Store::open(&dir)?;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            for (task, data) in store.verify()? {
                let path = out.join(format!("task_{task:02}.npz"));
                write_atomic(&path, &npz::task_npz(&data)).with_context(|| format!("writing {}", path.display()))?;
            }
            println!("{}: exported {} task(s) to {}", dir.display(), store.tasks().len(), out.display());
            Ok(())
        }
    }
}
