//! `omrl train …` and `omrl eval RUN …`.

use std::path::PathBuf;

use crate::analysis::eval_file_name;
use crate::lock::DirLock;
use crate::train::{
    RunSpec, TestProtocol, TrainOptions, eval_command_seed, evaluate_protocol, load_checkpoint, reopen,
    save_eval, train,
};
use anyhow::Context;
use clap::{Args, ValueEnum};

/// Arguments of `omrl train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Dataset store written by `omrl collect` (its family is the run's family).
    #[arg(long)]
    pub data: PathBuf,
    /// Run directory (must be new or empty unless --resume).
    #[arg(long)]
    pub out: PathBuf,
    /// Expected task family; an error if the store holds another.
    #[arg(long = "env")]
    pub family: Option<String>,
    /// Offline meta-RL method (`omrl methods` lists every registered one).
    #[arg(long, default_value = "csro")]
    pub method: String,
    /// Run seed: weights, every training step's sampling and every evaluation derive from it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Profile: paper (the reference's config), faithful (the budget of the paper's Point-Robot
    /// reproduction; measured 13 min to 2 h per Point-Robot run with two runs sharing a 2-core
    /// machine), fast (a quick look, ≈ 10 min), ci (seconds), or a path to a TOML file.
    #[arg(long, default_value = "paper")]
    pub profile: String,
    /// Continue the run in --out from its last checkpoint (same bits as an uninterrupted run).
    #[arg(long)]
    pub resume: bool,
    /// Stop after this many iterations in total; `--resume` later continues. 0 runs only the
    /// method's pre-training (CORRO, BOReL) and checkpoints it. Ctrl-C or SIGTERM also stops
    /// the run, at the next step, with a checkpoint that `--resume` continues bit for bit.
    #[arg(long, value_parser = super::steps_or_zero_flag)]
    pub max_iterations: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `omrl train`.
pub fn run_train(a: TrainArgs) -> anyhow::Result<()> {
    let opts = TrainOptions {
        data: a.data,
        family: a.family,
        method: a.method,
        seed: a.seed,
        profile: a.profile,
        out: a.out.clone(),
        resume: a.resume,
        max_iterations: a.max_iterations,
        progress: !a.quiet,
    };
    let report = train(&opts)?;
    let last = report.records.iter().rev().find_map(|r| r.eval.as_ref());
    eprintln!(
        "{} of {} iterations done → {}",
        report.iterations_done,
        report.iterations_planned,
        a.out.display()
    );
    if let Some(e) = last {
        eprintln!(
            "last evaluation (test tasks): online {:.3}, offline {:.3}, np {:.3}",
            e.online.average_return, e.offline.average_return, e.np.average_return
        );
    }
    Ok(())
}

/// Which tasks `omrl eval` scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TaskSet {
    /// The family's test tasks (the reported metric, docs/protocols.md §4.1; `omrl envs` gives each split).
    Test,
    /// The family's train tasks.
    Train,
}

/// Arguments of `omrl eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Run directory written by `omrl train`.
    pub run: PathBuf,
    /// Test protocol: offline (context from the task's offline data, docs/protocols.md §4.4), online (prior z and
    /// the agent's own trajectories, §4.2), np (CSRO's non-prior collection, §4.3), idaq
    /// (IDAQ's return-based selection among train-task representations, docs/methods.md §5.2) or
    /// ood-behaviour (a context from each stored behaviour checkpoint of every task, the OOD test
    /// of UNICORN, docs/protocols.md §4.8; needs a schema-2 store).
    #[arg(long)]
    pub protocol: TestProtocol,
    /// Tasks to evaluate.
    #[arg(long, value_enum, default_value = "test")]
    pub tasks: TaskSet,
    /// Dataset store, if it moved since training (must be the same data).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Evaluation seed (default: derived from the run seed). A result with a seed given goes to
    /// `RUN/eval/<protocol>-<tasks>-s<seed>.json`, beside the default seed's.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Reported-transition budget per run (`num_steps_per_eval`; default: the run's config).
    #[arg(long, value_parser = super::steps_flag)]
    pub budget: Option<usize>,
    /// Np's random-action steps t_r (default: half the budget, as the reference).
    #[arg(long, value_parser = super::steps_or_zero_flag)]
    pub random_steps: Option<usize>,
    /// Repeats per task (`num_evals`; default: the run's config, 2 in the reference).
    #[arg(long)]
    pub repeats: Option<usize>,
}

/// Runs `omrl eval`: scores the run's latest checkpoint (verified against its checksums first),
/// writes `RUN/eval/<protocol>-<tasks>.json` (a name per variant and seed,
/// [`eval_file_name`]). Holds the run directory's lock while it writes.
pub fn run_eval(a: EvalArgs) -> anyhow::Result<()> {
    let mut spec = RunSpec::read(&a.run)?;
    let p = &mut spec.protocol;
    p.num_steps_per_eval = a.budget.unwrap_or(p.num_steps_per_eval);
    p.random_steps = a.random_steps.or(p.random_steps);
    p.num_evals = a.repeats.unwrap_or(p.num_evals);
    p.validate().context("the --budget / --random-steps / --repeats given")?;
    let _lock = DirLock::acquire(&a.run, "the run directory")
        .with_context(|| format!("locking {}", a.run.display()))?;
    let inputs = reopen(&spec, a.data.as_deref())?;
    let (learner, records) = load_checkpoint(&a.run, &spec)?
        .with_context(|| format!("run {} has no checkpoint yet", a.run.display()))?;
    let tasks = match a.tasks {
        TaskSet::Test => inputs.data.test_tasks.clone(),
        TaskSet::Train => inputs.data.train_tasks.clone(),
    };
    let seed = a.seed.unwrap_or_else(|| eval_command_seed(&spec));
    let result = evaluate_protocol(&learner.eval_policy(), &inputs, &spec, a.protocol, &tasks, seed)?;
    let tasks_name = if a.tasks == TaskSet::Test { "test" } else { "train" };
    let name = eval_file_name(a.protocol, tasks_name, a.budget, a.random_steps, a.repeats, a.seed);
    let path = save_eval(&a.run, &name, &result)?;
    println!("| task | final return | returns of the reported trajectories |");
    println!("|---|---|---|");
    for t in &result.tasks {
        let curve: Vec<String> = t.all_returns.iter().map(|r| format!("{r:.2}")).collect();
        println!("| {} | {:.3} | {} |", t.task, t.final_return, curve.join(" "));
    }
    println!(
        "\n{} protocol, {} tasks, after {} iterations: average final return {:.3} → {}",
        a.protocol,
        tasks.len(),
        records.len(),
        result.average_return,
        path.display()
    );
    Ok(())
}

/// Arguments of `omrl reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// `point-robot`: the paper's Point-Robot material (Tables 1, 2, 7, the Figure 6 ablations,
    /// the IDAQ settings table; five datasets) and UNICORN's IID vs OOD-behaviour comparison. Any
    /// other family name: its Tables 1 and 2 and the IID vs OOD comparison.
    pub suite: String,
    /// Profile for the datasets and the training runs: faithful (the budget of the paper's
    /// Point-Robot reproduction, docs/reproducing.md), fast (a quick look whose CSRO and CORRO
    /// rows are outside the paper's bands), paper, ci, or a TOML file.
    #[arg(long, default_value = "faithful")]
    pub profile: String,
    /// Only these tables (comma-separated ids: table1, table2, ablation, table7, idaq-settings,
    /// iid-ood); only the datasets and runs they need are made.
    #[arg(long, value_delimiter = ',')]
    pub tables: Option<Vec<String>>,
    /// Only these methods' rows of those tables (comma-separated registered names): only their
    /// runs are made, e.g. to report the methods whose runs are done.
    #[arg(long, value_delimiter = ',')]
    pub methods: Option<Vec<String>>,
    /// Seeds 0..K of every method.
    #[arg(long, default_value_t = 3, value_parser = super::seeds_flag)]
    pub seeds: u64,
    /// Training runs at once (each also uses the cores for its matrix products).
    #[arg(long, default_value_t = 1, value_parser = super::jobs_flag)]
    pub jobs: usize,
    /// Directory of the dataset stores, one per family: DATA/FAMILY-PROFILE (collected if
    /// missing, resumed if partial).
    #[arg(long, default_value = "data")]
    pub data: PathBuf,
    /// Directory of the runs: RUNS/FAMILY-PROFILE/METHOD-sSEED.
    #[arg(long, default_value = "runs")]
    pub runs: PathBuf,
    /// Where the tables go (default results/SUITE/PROFILE).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Where the work runs: this machine, or a Slurm cluster as one job array per unit kind (the
    /// data and runs then live under --out, which every node must see; README, "On a cluster").
    #[arg(long, value_enum, default_value = "local")]
    pub backend: super::sweep::Backend,
    /// With --backend slurm: write the plan and the batch scripts, submit nothing.
    #[arg(long)]
    pub dry_run: bool,
}

/// Runs `omrl reproduce`.
pub fn run_reproduce(a: ReproduceArgs) -> anyhow::Result<()> {
    use crate::reproduce::{ReproduceOptions, default_out, reproduce};
    if a.backend == super::sweep::Backend::Slurm {
        anyhow::ensure!(
            a.methods.is_none(),
            "--methods selects rows of a local reproduction; on Slurm, write a sweep with `families` and `methods`"
        );
        let out = a.out.unwrap_or_else(|| default_out(&a.suite, &a.profile));
        let spec = crate::sweep::SweepSpec {
            name: a.suite.clone(),
            profile: a.profile,
            families: Vec::new(),
            methods: Vec::new(),
            suite: Some(a.suite),
            tables: a.tables,
            seeds: a.seeds,
            overrides: toml::Table::new(),
            slurm: crate::sweep::slurm::SlurmSection::default(),
        };
        let spec = crate::sweep::prepare_spec(spec, std::path::Path::new("omrl reproduce"), &out)?;
        super::sweep::print_submitted(&crate::sweep::slurm::submit_prepared(spec, &out, a.dry_run)?);
        eprintln!("status: omrl sweep status {}", out.display());
        return Ok(());
    }
    let opts = ReproduceOptions {
        out: a.out.unwrap_or_else(|| default_out(&a.suite, &a.profile)),
        suite: a.suite,
        tables: a.tables,
        methods: a.methods,
        profile: a.profile,
        seeds: a.seeds,
        jobs: a.jobs,
        data: a.data,
        runs: a.runs,
        progress: !a.quiet,
        command: None,
    };
    reproduce(&opts)?;
    eprintln!("tables → {}", opts.out.join("tables.md").display());
    Ok(())
}
