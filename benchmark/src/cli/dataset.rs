//! `omrl dataset inspect|verify|upgrade|export`.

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
        /// One row per checkpoint and policy kind, averaged over the tasks, instead of one row
        /// per task and checkpoint.
        #[arg(long)]
        by_checkpoint: bool,
    },
    /// Check the manifest and every task file (checksums, dimensions, flags); exit 1 on a problem.
    Verify {
        /// Store directory.
        dir: PathBuf,
    },
    /// Regenerate a schema-1 store (written before stores kept behaviour-policy weights) as a
    /// schema-2 store in --out: the same collection again, each task checked to give the stored
    /// data exactly, now with its policy files (the ood-behaviour protocol needs them). Runs
    /// trained on the old store accept the new one; move it into the old one's place or pass
    /// `omrl eval --data`.
    Upgrade {
        /// The schema-1 store.
        dir: PathBuf,
        /// Where the schema-2 store goes (a new or empty directory, or an interrupted upgrade).
        #[arg(long)]
        out: PathBuf,
        /// Tasks regenerated at once.
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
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

/// One checkpoint and policy kind, across tasks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AcrossTasks {
    /// Checkpoint label.
    pub checkpoint: u32,
    /// Deterministic or stochastic episodes.
    pub deterministic: bool,
    /// Tasks with this checkpoint.
    pub tasks: usize,
    /// Episodes per task (of the first task).
    pub episodes_per_task: usize,
    /// Mean over tasks of the task's mean episode return.
    pub mean_return: f64,
    /// Lowest task mean.
    pub worst_task: f64,
    /// Highest task mean.
    pub best_task: f64,
    /// Mean over tasks of the behaviour metric, when the family has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_metric: Option<(String, f64)>,
}

fn across_tasks(rows: &[TaskInspection]) -> Vec<AcrossTasks> {
    let mut groups: std::collections::BTreeMap<(u32, bool), Vec<&CheckpointSummary>> = Default::default();
    for r in rows {
        for c in &r.checkpoints {
            groups.entry((c.checkpoint, c.deterministic)).or_default().push(c);
        }
    }
    groups
        .into_iter()
        .map(|((checkpoint, deterministic), cs)| {
            let means: Vec<f64> = cs.iter().map(|c| c.mean_return).collect();
            let metric = cs[0].mean_metric.as_ref().map(|(name, _)| {
                let sum: f64 = cs.iter().filter_map(|c| c.mean_metric.as_ref()).map(|(_, v)| v).sum();
                (name.clone(), sum / cs.len() as f64)
            });
            AcrossTasks {
                checkpoint,
                deterministic,
                tasks: cs.len(),
                episodes_per_task: cs[0].episodes,
                mean_return: means.iter().sum::<f64>() / means.len() as f64,
                worst_task: means.iter().copied().fold(f64::INFINITY, f64::min),
                best_task: means.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                mean_metric: metric,
            }
        })
        .collect()
}

/// Runs an `omrl dataset` subcommand.
pub fn run(cmd: DatasetCommand) -> anyhow::Result<()> {
    match cmd {
        DatasetCommand::Inspect { dir, json, by_checkpoint } => {
            let store = Store::open(&dir)?;
            let split = &store.manifest().split;
            let metric = omrl_sim::family_by_name(&store.manifest().family)?.behaviour_metric();
            let mut rows = Vec::new();
            for (task, data) in store.verify()? {
                let half = if split.test.contains(&task) { "test" } else { "train" };
                rows.push(TaskInspection { task, split: half, checkpoints: data.summaries(metric.as_ref()) });
            }
            let metric_header = metric.map_or(String::new(), |m| format!(" mean {} per step |", m.name));
            let metric_cell =
                |v: &Option<(String, f64)>| v.as_ref().map_or(String::new(), |(_, x)| format!(" {x:.3} |"));
            let metric_rule = if metric.is_some() { "---|" } else { "" };
            let m = store.manifest();
            if by_checkpoint {
                let summary = across_tasks(&rows);
                if json {
                    println!("{}", serde_json::to_string_pretty(&summary)?);
                    return Ok(());
                }
                println!(
                    "# {} — mean over {} task(s) of each task's mean episode return\n",
                    m.family,
                    rows.len()
                );
                println!(
                    "| checkpoint | policy | tasks | episodes/task | mean return | worst task | best task |{metric_header}"
                );
                println!("|---|---|---|---|---|---|---|{metric_rule}");
                for c in &summary {
                    let kind = if c.deterministic { "deterministic" } else { "stochastic" };
                    println!(
                        "| {} | {kind} | {} | {} | {:.3} | {:.3} | {:.3} |{}",
                        c.checkpoint,
                        c.tasks,
                        c.episodes_per_task,
                        c.mean_return,
                        c.worst_task,
                        c.best_task,
                        metric_cell(&c.mean_metric)
                    );
                }
                return Ok(());
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
                return Ok(());
            }
            println!(
                "# {} — {} task(s), profile `{}`, seed {}, omrl {} ({})\n",
                m.family,
                m.files.len(),
                m.generator.profile,
                m.generator.seed,
                m.omrl_version,
                m.git_revision
            );
            println!(
                "| task | split | checkpoint | policy | transitions | episodes | mean return | min | max |{metric_header}"
            );
            println!("|---|---|---|---|---|---|---|---|---|{metric_rule}");
            for r in &rows {
                for c in &r.checkpoints {
                    let kind = if c.deterministic { "deterministic" } else { "stochastic" };
                    println!(
                        "| {} | {} | {} | {kind} | {} | {} | {:.3} | {:.3} | {:.3} |{}",
                        r.task,
                        r.split,
                        c.checkpoint,
                        c.transitions,
                        c.episodes,
                        c.mean_return,
                        c.min_return,
                        c.max_return,
                        metric_cell(&c.mean_metric)
                    );
                }
            }
            Ok(())
        }
        DatasetCommand::Upgrade { dir, out, jobs, quiet } => {
            let report = crate::collect::upgrade(&dir, &out, jobs, !quiet)?;
            println!(
                "{}: schema-2 copy of {} written ({} task(s) regenerated and checked, {} already done) in {:.0} s",
                out.display(),
                dir.display(),
                report.collected.len(),
                report.skipped.len(),
                report.wall.as_secs_f64()
            );
            Ok(())
        }
        DatasetCommand::Verify { dir } => {
            let store = Store::open(&dir)?;
            let tasks = store.verify()?;
            let transitions: usize = tasks.iter().map(|(_, d)| d.len()).sum();
            let missing = store.manifest().task_params.len() - tasks.len();
            println!(
                "{}: OK — {} `{}` task file(s), {transitions} transitions, all checksums match{}\n\
                 data checksum {} (what run.json's data_checksum names; docs/dataset.md §2.4)",
                dir.display(),
                tasks.len(),
                store.manifest().family,
                if missing > 0 {
                    format!(" ({missing} task(s) of the family not collected)")
                } else {
                    String::new()
                },
                store.manifest().data_checksum()
            );
            Ok(())
        }
        DatasetCommand::Export { dir, npz: out } => {
            let store = Store::open(&dir)?;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            for (task, data) in store.verify()? {
                let path = out.join(format!("task_{task:02}.npz"));
                write_atomic(&path, &npz::task_npz(&data))
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            println!("{}: exported {} task(s) to {}", dir.display(), store.tasks().len(), out.display());
            Ok(())
        }
    }
}
