//! Reading run directories for a report: `run.json`, `progress.jsonl` and any `eval/*.json`,
//! each checked so that a bad file is reported by name (and line) instead of skewing a table.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail, ensure};
use omrl_agents::protocol::{Protocol, ProtocolResult};

use crate::train::{EVAL_DIR, IterationEval, IterationRecord, PRETRAIN_FILE, PROGRESS_JSONL, RunSpec};

/// The task sets `omrl eval` scores, as they appear in `eval/<protocol>-<tasks>.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskSet {
    /// The test tasks: the reported metric.
    Test,
    /// The train tasks: how well the tasks trained on are solved.
    Train,
}

impl TaskSet {
    /// Both, test first.
    pub const ALL: [TaskSet; 2] = [TaskSet::Test, TaskSet::Train];

    /// The name used in file names and tables (`test`, `train`).
    pub fn name(self) -> &'static str {
        match self {
            TaskSet::Test => "test",
            TaskSet::Train => "train",
        }
    }
}

/// The protocols in the order a report draws and tabulates them (the paper's CSRO setting, Np,
/// first).
pub const ORDER: [Protocol; 3] = [Protocol::Np, Protocol::Online, Protocol::Offline];

/// One `omrl eval` result found in a run's `eval/` directory.
#[derive(Debug, Clone)]
pub struct EvalFile {
    /// Its protocol.
    pub protocol: Protocol,
    /// Its task set.
    pub tasks: TaskSet,
    /// Its path relative to the run directory (`eval/np-test.json`), for tables.
    pub name: String,
    /// The result.
    pub result: ProtocolResult,
}

/// Everything a report reads from one run directory.
#[derive(Debug, Clone)]
pub struct RunData {
    /// The run directory as given.
    pub dir: PathBuf,
    /// `run.json`.
    pub spec: RunSpec,
    /// `progress.jsonl`, in file order (epochs strictly increasing).
    pub records: Vec<IterationRecord>,
    /// The `eval/<protocol>-<tasks>.json` files present.
    pub evals: Vec<EvalFile>,
}

impl RunData {
    /// The last record with an evaluation (a loaded run always has one).
    pub fn last_evaluated(&self) -> (usize, &IterationEval) {
        self.records
            .iter()
            .rev()
            .find_map(|r| r.eval.as_ref().map(|e| (r.epoch, e)))
            .expect("load_run refuses runs without an evaluated iteration")
    }

    /// `(epoch, evaluation)` of every evaluated iteration, in order.
    pub fn evaluated(&self) -> Vec<(usize, &IterationEval)> {
        self.records.iter().filter_map(|r| r.eval.as_ref().map(|e| (r.epoch, e))).collect()
    }

    /// The `omrl eval` result for `protocol` on `tasks`, if the run has one.
    pub fn eval(&self, protocol: Protocol, tasks: TaskSet) -> Option<&EvalFile> {
        self.evals.iter().find(|e| e.protocol == protocol && e.tasks == tasks)
    }

    /// The seconds the run recorded making itself: every iteration's `Train Time (s)` and
    /// `Eval Time (s)`, plus the pre-training's `wall_time_s` (`pretrain.json`) where the method
    /// pre-trains. Machine-dependent; how long a from-scratch run took, however often resumed.
    pub fn recorded_seconds(&self) -> anyhow::Result<f64> {
        let iterations: f64 = self.records.iter().map(|r| r.train_time_s + r.eval_time_s).sum();
        let path = self.dir.join(PRETRAIN_FILE);
        if !path.exists() {
            return Ok(iterations);
        }
        let text = crate::bounded::read_text(&path).with_context(|| format!("reading {}", path.display()))?;
        let report: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let pretrain = report["wall_time_s"]
            .as_f64()
            .with_context(|| format!("{}: no number `wall_time_s`", path.display()))?;
        Ok(iterations + pretrain)
    }
}

/// One protocol's summary in an iteration's evaluation.
pub fn summary_of(e: &IterationEval, protocol: Protocol) -> &crate::train::ProtocolSummary {
    match protocol {
        Protocol::Online => &e.online,
        Protocol::Offline => &e.offline,
        Protocol::Np => &e.np,
    }
}

/// Parses `progress.jsonl` text; `path` names the file in errors, with the 1-based line number.
/// Blank lines are skipped; epochs must increase from line to line.
pub fn parse_progress(text: &str, path: &Path) -> anyhow::Result<Vec<IterationRecord>> {
    let mut records: Vec<IterationRecord> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let record: IterationRecord = serde_json::from_str(line)
            .with_context(|| format!("{} line {}: not an iteration record", path.display(), i + 1))?;
        if let Some(prev) = records.last() {
            ensure!(
                record.epoch > prev.epoch,
                "{} line {}: epoch {} does not follow epoch {}",
                path.display(),
                i + 1,
                record.epoch,
                prev.epoch
            );
        }
        records.push(record);
    }
    Ok(records)
}

/// Reads `RUN/eval/<protocol>-<tasks>.json` for every protocol and task set present.
fn load_evals(run: &Path) -> anyhow::Result<Vec<EvalFile>> {
    let mut evals = Vec::new();
    for tasks in TaskSet::ALL {
        for protocol in Protocol::ALL {
            let name = format!("{EVAL_DIR}/{protocol}-{}.json", tasks.name());
            let path = run.join(&name);
            if !path.exists() {
                continue;
            }
            let text =
                crate::bounded::read_text(&path).with_context(|| format!("reading {}", path.display()))?;
            let result: ProtocolResult = serde_json::from_str(&text)
                .with_context(|| format!("parsing {} (an `omrl eval` result)", path.display()))?;
            ensure!(
                result.protocol == protocol.to_string(),
                "{}: holds a `{}` result, not `{protocol}`",
                path.display(),
                result.protocol
            );
            evals.push(EvalFile { protocol, tasks, name, result });
        }
    }
    Ok(evals)
}

/// Reads one run directory. Errors name the file (and the line of `progress.jsonl`), and a run
/// without any evaluated iteration is refused.
pub fn load_run(run: &Path) -> anyhow::Result<RunData> {
    let spec = RunSpec::read(run)?;
    let path = run.join(PROGRESS_JSONL);
    let text = crate::bounded::read_text(&path).with_context(|| format!("reading {}", path.display()))?;
    let records = parse_progress(&text, &path)?;
    if !records.iter().any(|r| r.eval.is_some()) {
        bail!(
            "{}: no evaluated iteration yet ({} iteration records, none with an evaluation)",
            path.display(),
            records.len()
        );
    }
    let evals = load_evals(run)?;
    Ok(RunData { dir: run.to_path_buf(), spec, records, evals })
}

/// Checks that `runs` are seeds of one experiment: the same family, method, profile and resolved
/// configs (up to the sections the method does not read, [`RunSpec::method_config`]), and no seed
/// twice (a run is a pure function of its config and seed, so a repeated
/// seed would count one result twice).
pub fn check_same_experiment(runs: &[RunData]) -> anyhow::Result<()> {
    let Some(first) = runs.first() else { bail!("no run to report on") };
    let a = &first.spec;
    for other in &runs[1..] {
        let b = &other.spec;
        let (da, db) = (first.dir.display(), other.dir.display());
        for (what, x, y) in [
            ("family", &a.family, &b.family),
            ("method", &a.method, &b.method),
            ("profile", &a.profile, &b.profile),
        ] {
            ensure!(x == y, "cannot aggregate runs of different {what}: {da} has `{x}`, {db} has `{y}`");
        }
        ensure!(
            a.method_config() == b.method_config() && a.protocol == b.protocol,
            "cannot aggregate {da} and {db}: same profile `{}` but different resolved configs in run.json",
            a.profile
        );
    }
    for (i, x) in runs.iter().enumerate() {
        if let Some(y) = runs[..i].iter().find(|y| y.spec.seed == x.spec.seed) {
            bail!(
                "{} and {} have the same seed {}: that is one result counted twice",
                y.dir.display(),
                x.dir.display(),
                x.spec.seed
            );
        }
    }
    Ok(())
}
