//! `omrl sweep …`: a user's grid of families × methods × seeds (crate::sweep).

use std::path::PathBuf;

use clap::Subcommand;

/// `omrl sweep` subcommands.
#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Run (or resume) the sweep a TOML file describes, into --out.
    ///
    /// The file names the grid and a profile, and it may set meta-training keys for every family:
    ///
    ///   name = "pull-vs-csro"
    ///   profile = "fast"                 # built in, or a path to a profile TOML
    ///   families = ["point-robot"]
    ///   methods = ["csro", "focal", "focal-pull"]
    ///   seeds = 5
    ///   [overrides]                      # dotted keys, checked as a profile's are
    ///   "num_iterations" = 8
    ///   "pull.pull_weight" = 0.5
    ///
    /// Writes OUT/sweep.toml (the file as read), OUT/profile.toml (the profile with the
    /// overrides), OUT/plan.json (the units: collect → pretrain, for runs whose method
    /// pre-trains → train → score → tables), collects OUT/data/FAMILY-profile, trains
    /// OUT/runs/FAMILY-profile/METHOD-sSEED and writes OUT/tables.md with every method under
    /// every protocol, the context shift, and the IQM, median and probability of improvement
    /// with bootstrap intervals (aggregates.csv|json per family). Run the same command again to
    /// finish an interrupted sweep; Ctrl-C checkpoints the runs in training first.
    ///
    /// With --backend slurm the units go to a Slurm cluster as job arrays, one per kind (and
    /// one train and score array more for the runs that pre-train), each run's unit after that
    /// run's previous one (OUT/slurm/*.sbatch, logs in OUT/logs/KIND-INDEX.log, job ids in
    /// OUT/slurm/jobs.json), every element running `omrl sweep unit` with this binary; a shared
    /// filesystem is assumed. A [slurm] section sets partition, account, qos, extra sbatch
    /// lines, and per kind ([slurm.train] …) time, cpus_per_task and mem. Running it again
    /// submits only what is not done (refused while the sweep's jobs are still queued);
    /// --dry-run writes the scripts without submitting. A unit sent SIGTERM (preemption,
    /// scancel, time limit) checkpoints at its next step; --requeue brings it back.
    ///
    /// Example: omrl sweep run my-sweep.toml --out results/my-sweep --jobs 2
    /// Example: omrl sweep run my-sweep.toml --out /shared/my-sweep --backend slurm
    #[command(verbatim_doc_comment)]
    Run {
        /// The sweep file.
        file: PathBuf,
        /// Output directory (one sweep per directory).
        #[arg(long)]
        out: PathBuf,
        /// Training runs at once.
        #[arg(long, default_value_t = 1, value_parser = super::jobs_flag)]
        jobs: usize,
        /// Where the units run: this machine's pool, or a Slurm cluster.
        #[arg(long, value_enum, default_value = "local")]
        backend: Backend,
        /// Write the plan, the derived profile (and the batch scripts), run nothing.
        #[arg(long)]
        dry_run: bool,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Run one unit of the plan of the sweep in DIR: what each Slurm array element runs.
    Unit {
        /// The sweep's output directory.
        dir: PathBuf,
        /// The unit's kind.
        #[arg(value_enum)]
        kind: crate::sweep::UnitKind,
        /// Its index among the plan's units of that kind.
        index: usize,
    },
    /// Rewrite the tables of the sweep in DIR from its finished units (the plan's last unit):
    /// tables.md, the method × protocol matrix, the aggregate metrics and their plots. Refused,
    /// naming them, while any other unit is not done.
    Report {
        /// The sweep's output directory.
        dir: PathBuf,
    },
    /// Where every unit of the sweep in DIR stands: done, running, pending, failed (with its
    /// log) or missing, from its files and, for a sweep on Slurm, `squeue`; exits 1 while any
    /// unit is not done.
    Status {
        /// The sweep's output directory.
        dir: PathBuf,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
}

/// Where `omrl sweep run` runs the units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// This machine, `--jobs` runs at once.
    Local,
    /// A Slurm cluster, through `sbatch`.
    Slurm,
}

/// One line per submitted array: its kind, units, job id and script.
pub fn print_submitted(arrays: &[crate::sweep::slurm::Submitted]) {
    for s in arrays {
        let job = s.job.as_deref().unwrap_or("not submitted");
        eprintln!("{:?}: {} units, job {job}, {}", s.kind, s.indices.len(), s.script.display());
    }
}

/// Runs an `omrl sweep` subcommand.
pub fn run(cmd: SweepCommand) -> anyhow::Result<()> {
    match cmd {
        SweepCommand::Run { file, out, backend: Backend::Slurm, dry_run, .. } => {
            print_submitted(&crate::sweep::slurm::submit(&file, &out, dry_run)?);
            Ok(())
        }
        SweepCommand::Unit { dir, kind, index } => crate::sweep::run_unit(&dir, kind, index),
        SweepCommand::Report { dir } => {
            crate::sweep::run_unit(&dir, crate::sweep::UnitKind::Tables, 0)?;
            eprintln!("tables → {}", dir.join("tables.md").display());
            Ok(())
        }
        SweepCommand::Run { file, out, jobs, backend: Backend::Local, dry_run, quiet } => {
            crate::sweep::run(&file, &out, jobs, !quiet, dry_run)?;
            let what = if dry_run { crate::sweep::PLAN_FILE } else { "tables.md" };
            eprintln!("{} → {}", if dry_run { "plan" } else { "tables" }, out.join(what).display());
            Ok(())
        }
        SweepCommand::Status { dir, json } => {
            let s = crate::sweep::status(&dir)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                println!(
                    "| units | done | running | pending | failed | missing |\n|---|---|---|---|---|---|"
                );
                for k in &s.kinds {
                    println!(
                        "| {} | {} | {} | {} | {} | {} |",
                        serde_json::to_value(k.kind)?.as_str().unwrap_or("?"),
                        k.done,
                        k.running,
                        k.pending,
                        k.failed,
                        k.missing
                    );
                }
                println!("\nScheduler: {}.", s.queue);
                for u in s.units.iter().take(40) {
                    let state = serde_json::to_value(u.state)?;
                    let log = u.log.as_ref().map_or(String::new(), |l| format!(" (log: {})", l.display()));
                    println!("{}: {}{log}", state.as_str().unwrap_or("?"), u.id);
                }
                if s.units.len() > 40 {
                    println!("… and {} more (--json lists them all)", s.units.len() - 40);
                }
            }
            anyhow::ensure!(s.complete(), "{} units of {} are not done", s.units.len(), dir.display());
            Ok(())
        }
    }
}
