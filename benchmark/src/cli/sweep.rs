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
    /// overrides), OUT/plan.json (the units: collect → train → score → tables), collects
    /// OUT/data/FAMILY-profile, trains OUT/runs/FAMILY-profile/METHOD-sSEED and writes
    /// OUT/tables.md with every method under every protocol, the context shift, and the IQM,
    /// median and probability of improvement with bootstrap intervals (aggregates.csv|json per
    /// family). Run the same command again to finish an interrupted sweep.
    ///
    /// Example: omrl sweep run my-sweep.toml --out results/my-sweep --jobs 2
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
        /// Write the plan and the derived profile, run nothing.
        #[arg(long)]
        dry_run: bool,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Which units of the sweep in DIR are done, read from its files; exits 1 while any is not.
    Status {
        /// The sweep's output directory.
        dir: PathBuf,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
}

/// Runs an `omrl sweep` subcommand.
pub fn run(cmd: SweepCommand) -> anyhow::Result<()> {
    match cmd {
        SweepCommand::Run { file, out, jobs, dry_run, quiet } => {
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
                println!("| units | done | not done |\n|---|---|---|");
                for (kind, done, missing) in &s.kinds {
                    println!(
                        "| {} | {done} | {missing} |",
                        serde_json::to_value(kind)?.as_str().unwrap_or("?")
                    );
                }
                for id in s.missing.iter().take(20) {
                    println!("not done: {id}");
                }
            }
            anyhow::ensure!(s.complete(), "{} units of {} are not done", s.missing.len(), dir.display());
            Ok(())
        }
    }
}
