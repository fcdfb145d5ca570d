//! The `omrl` command line: its arguments (clap) and the dispatch to the commands' drivers. The
//! binary's `main` only calls [`main`], so a test crate can build the same program as its own
//! binary and run it as a user would (tests/tests/cli.rs, tests/tests/hostile_inputs.rs).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::cli;

/// omrl — a deterministic, pure-Rust benchmark suite for offline meta-reinforcement learning
/// (CSRO, NeurIPS 2023, and its baselines).
///
/// Typical first run (the paper's Point-Robot tables, resumable):
///   omrl reproduce point-robot --profile faithful
/// a quick look at a shortened budget (does not reproduce every row):
///   omrl reproduce point-robot --profile fast
/// or step by step:
///   omrl collect point-robot --profile fast --out data/point-robot
///   omrl train --data data/point-robot --method csro --profile fast --seed 0 --out runs/csro-s0
#[derive(Debug, Parser)]
#[command(name = "omrl", version, about, long_about, verbatim_doc_comment)]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train one SAC behaviour policy per task and write the offline dataset store.
    ///
    /// Follows the CSRO reference's data generation: SAC per task, and at
    /// every checkpoint 1 (point) or 20 deterministic and 50 stochastic episodes dumped. The store
    /// is DIR/manifest.json plus DIR/task_NN.safetensors. Re-running the same command resumes: finished
    /// tasks are verified and skipped, an interrupted task is redone from scratch.
    #[command(verbatim_doc_comment)]
    Collect(cli::collect::CollectArgs),
    /// Inspect, verify or export a dataset store.
    #[command(subcommand)]
    Dataset(cli::dataset::DatasetCommand),
    /// Show a profile's resolved settings (built in: paper, faithful, fast, ci).
    Profile {
        /// Profile name or path to a TOML file.
        name: String,
    },
    /// List the task families with their dimensions, timestep, horizon and what varies.
    Envs,
    /// List the offline meta-RL methods (`omrl train --method NAME`).
    Methods,
    /// Inspect one environment (e.g. a seeded rollout as CSV).
    #[command(subcommand)]
    Env(cli::env::EnvCommand),
    /// Train an offline meta-RL method on a dataset store (checkpoints every iteration, --resume).
    ///
    /// Follows the reference's outer loop: iterations of training steps, an evaluation of the
    /// online, offline and Np protocols on the test tasks after each (docs/protocols.md), and a
    /// checkpoint after each: Ctrl-C or kill -9 loses at most the current iteration,
    /// and `--resume` ends with the same bits as an uninterrupted run. Writes RUN/run.json,
    /// RUN/progress.csv (the reference's columns), RUN/progress.jsonl and RUN/checkpoint/.
    ///
    /// Example: omrl train --data data/point-robot --profile fast --seed 0 --out runs/csro-s0
    #[command(verbatim_doc_comment)]
    Train(cli::train::TrainArgs),
    /// Reproduce the paper's tables: datasets, methods × seeds, every protocol, tables.
    ///
    /// SUITE `point-robot` is the paper's Point-Robot material: Tables 1, 2 and 7, the Figure 6
    /// ablations and the IDAQ settings table, over five datasets (dense, sparse, IDAQ settings
    /// A/B/C), and UNICORN's IID vs OOD-behaviour context table (iid-ood); any other family name
    /// gives its Tables 1 and 2 and iid-ood. Collects (or reuses) each dataset, trains the tables'
    /// methods for seeds 0..K, scores each run under Np, the online prior protocol, the offline
    /// context and IDAQ's collection (and OOD-behaviour contexts where iid-ood asks) with its
    /// measured context shift, and writes OUT/tables.md (+ .json, .csv, per-dataset shift tables
    /// and t-SNE figures) with the paper's numbers beside ours. Interrupted, the same command
    /// continues where it stopped. With --backend slurm the same work goes to a Slurm cluster as
    /// a sweep (omrl sweep).
    ///
    /// Example: omrl reproduce point-robot --profile faithful --seeds 3 --tables table1,table2
    /// Example: omrl reproduce point-robot --tables iid-ood --methods csro,unicorn
    /// Example: omrl reproduce point-robot --profile faithful --backend slurm --out /shared/faithful
    #[command(verbatim_doc_comment)]
    Reproduce(cli::train::ReproduceArgs),
    /// Evaluate a trained run under one test protocol; writes `RUN/eval/<protocol>-<tasks>.json`
    /// (with `-s<seed>` for a seed given). The checkpoint is verified against its checksums first.
    Eval(cli::train::EvalArgs),
    /// Measure a run's context shift: how far each protocol's task representations lie from
    /// those inferred from the tasks' offline data (mean distance, normalised by the distance
    /// between tasks, and a linear probe's task accuracy); writes RUN/eval/shift-test.json.
    /// With --tsne also RUN/tsne.svg, the t-SNE of test-task representations (paper Figure 8).
    ///
    /// Example: omrl shift runs/csro-s0 --protocol np,online --tsne
    #[command(verbatim_doc_comment)]
    Shift(cli::analysis::ShiftArgs),
    /// Report on a run, or aggregate seeds of one experiment: RUN/report.md, report.json,
    /// report.csv, curves.svg and (with `omrl eval` results) adaptation.svg.
    Report(cli::report::ReportArgs),
    /// Speed benchmarks; results are printed as Markdown (and JSON with --json).
    #[command(subcommand)]
    Bench(cli::bench::BenchCommand),
    /// Your own comparison: families × methods × seeds from a TOML file, with every protocol,
    /// the context shift and aggregate metrics (`omrl sweep run --help` shows the file format).
    #[command(subcommand)]
    Sweep(cli::sweep::SweepCommand),
}

/// Restores the default action of SIGPIPE, which Rust programs ignore, so that `omrl … | head`
/// ends quietly when the reader closes the pipe instead of panicking in `println!`.
#[cfg(unix)]
fn end_quietly_on_closed_pipe() {
    // SAFETY: called first in `main`, before any thread exists; SIG_DFL is a valid action.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The `omrl` program: parses the process arguments, runs the command, prints an error chain
/// naming the file or key on failure.
pub fn main() -> ExitCode {
    #[cfg(unix)]
    end_quietly_on_closed_pipe();
    // Large tensors otherwise cost a page-fault storm per allocation (results are unaffected).
    omrl_agents::alloc::retain_freed_memory();
    let args = Args::parse();
    // A kernel path forced with OMRL_ISA must exist and run on this CPU (docs/determinism.md).
    if let Err(e) = omrl_kernels::isa::check_env() {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    // The main thread is worker 0 of the pool its products run on (docs/determinism.md §Threads).
    omrl_kernels::pool::adopt_main_thread();
    let result = match args.command {
        Command::Collect(a) => cli::collect::run(a),
        Command::Dataset(c) => cli::dataset::run(c),
        Command::Profile { name } => cli::show_profile(&name),
        Command::Envs => cli::list_envs(),
        Command::Methods => cli::list_methods(),
        Command::Env(c) => cli::env::run(c),
        Command::Bench(c) => cli::bench::run(c),
        Command::Report(a) => cli::report::run(a),
        Command::Train(a) => cli::train::run_train(a),
        Command::Eval(a) => cli::train::run_eval(a),
        Command::Shift(a) => cli::analysis::run(a),
        Command::Reproduce(a) => cli::train::run_reproduce(a),
        Command::Sweep(c) => cli::sweep::run(c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cli_definition_is_consistent() {
        use clap::CommandFactory;
        Args::command().debug_assert();
    }
}
