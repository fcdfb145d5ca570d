//! Running a protocol on a family's tasks and aggregating the runs (docs/protocols.md §4.1,
//! §4.5).

use omrl_sim::TaskFamily;
use omrl_sim::seeding::stream;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::collect::ContextCollector;
use super::config::{ProtocolConfig, ProtocolError};
use super::record::EpisodeLog;
use crate::backbone::MetaPolicy;
use crate::backbone::TaskBuffer;

/// The offline buffer of a task, by task index (`None` where there is none); only collectors
/// that read offline data (docs/protocols.md §4.4) call it.
pub type OfflineLookup<'a> = dyn Fn(usize) -> Option<&'a TaskBuffer> + Sync + 'a;

/// One task's runs and their aggregates (docs/protocols.md §4.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskResult {
    /// The task index in its family.
    pub task: usize,
    /// Mean over the repeats of the last reported trajectory's return (docs/protocols.md §4.5 `final_return`).
    pub final_return: f64,
    /// `all_returns[k]`: mean over the repeats of the k-th reported trajectory's return, over the
    /// trajectories every repeat has (docs/protocols.md §4.5: truncated to the shortest repeat).
    pub all_returns: Vec<f64>,
    /// Every repeat's log, in repeat order.
    pub runs: Vec<EpisodeLog>,
}

impl TaskResult {
    /// Aggregates the runs of one task. Every run reports at least one trajectory, as the
    /// collectors run while fewer than `num_steps_per_eval ≥ 1` transitions are reported.
    pub(super) fn from_runs(task: usize, runs: Vec<EpisodeLog>) -> Self {
        let n = runs.len() as f64;
        let last = |r: &EpisodeLog| r.trajectories.last().expect("a run reports at least one trajectory").ret;
        let final_return = runs.iter().map(last).sum::<f64>() / n;
        let shortest = runs.iter().map(|r| r.trajectories.len()).min().unwrap_or(0);
        let all_returns =
            (0..shortest).map(|k| runs.iter().map(|r| r.trajectories[k].ret).sum::<f64>() / n).collect();
        Self { task, final_return, all_returns, runs }
    }
}

/// A protocol's results on a list of tasks (docs/protocols.md §4.5), ready to write as JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProtocolResult {
    /// The collector's name (`offline`, `online`, `np`, …).
    pub protocol: String,
    /// The seed the run streams were derived from.
    pub seed: u64,
    /// The settings used.
    pub config: ProtocolConfig,
    /// Per task, in the order asked for.
    pub tasks: Vec<TaskResult>,
    /// Mean of `final_return` over the tasks: the reference's
    /// `Average_{Online,Offline,NpOnline}Return_all_test_tasks` (docs/protocols.md §4.5).
    pub average_return: f64,
    /// Mean over the tasks of `all_returns`, truncated to the shortest task's curve (docs/protocols.md §4.5
    /// `avg_test_*_all_return`; the reference stacks curves of equal length only).
    pub average_curve: Vec<f64>,
    /// What each of a task's runs read, by run index, where runs differ by their input: the
    /// OOD-behaviour protocol's sources (docs/protocols.md §4.8). Empty for repeats.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub context_sources: Vec<String>,
}

/// Runs `collector` on each of `tasks` of `family`, [`ContextCollector::runs_per_task`] times each
/// (`cfg.num_evals` repeats, or one run per OOD source), and aggregates (docs/protocols.md §4.1,
/// §4.5, §4.8).
///
/// Every run gets a fresh env (`family.make_env(task)`) and its own RNG stream
/// `stream(seed, &["eval", collector.name(), task, repeat])` (task and repeat in decimal), so the
/// runs are independent of each other and of the order rayon runs them in: the result is the same
/// for every thread count. Runs are collected in (task, repeat) order. `offline(task)` supplies
/// the task's offline buffer to collectors that read one (§4.4); pass `&|_| None` otherwise.
/// Errors: an invalid `cfg`, an empty task list, a task outside the family, or the first failing
/// run in that order.
pub fn evaluate(
    policy: &dyn MetaPolicy,
    family: &dyn TaskFamily,
    tasks: &[usize],
    collector: &dyn ContextCollector,
    offline: &OfflineLookup<'_>,
    cfg: &ProtocolConfig,
    seed: u64,
) -> Result<ProtocolResult, ProtocolError> {
    cfg.validate()?;
    if tasks.is_empty() {
        return Err(ProtocolError::Config("evaluate needs at least one task".into()));
    }
    let num_tasks = family.num_tasks();
    if let Some(&task) = tasks.iter().find(|&&t| t >= num_tasks) {
        return Err(ProtocolError::TaskOutOfRange { task, num_tasks });
    }
    let runs = collector.runs_per_task(cfg);
    let jobs: Vec<(usize, usize)> =
        tasks.iter().flat_map(|&task| (0..runs).map(move |repeat| (task, repeat))).collect();
    let logs: Vec<Result<EpisodeLog, ProtocolError>> = jobs
        .par_iter()
        .map(|&(task, repeat)| {
            let mut rng = stream(seed, &["eval", collector.name(), &task.to_string(), &repeat.to_string()]);
            let mut env = family.make_env(task);
            collector
                .run(policy, env.as_mut(), offline(task), cfg, &mut rng, repeat)
                .map_err(|e| ProtocolError::Run { task, repeat, source: Box::new(e) })
        })
        .collect();
    let mut logs = logs.into_iter();
    let mut results = Vec::with_capacity(tasks.len());
    for &task in tasks {
        let task_runs = logs.by_ref().take(runs).collect::<Result<Vec<_>, _>>()?;
        results.push(TaskResult::from_runs(task, task_runs));
    }
    Ok(aggregate(collector.name(), seed, cfg, results))
}

/// The averages over tasks (docs/protocols.md §4.5).
pub(super) fn aggregate(
    protocol: &str,
    seed: u64,
    cfg: &ProtocolConfig,
    tasks: Vec<TaskResult>,
) -> ProtocolResult {
    let n = tasks.len() as f64;
    let average_return = tasks.iter().map(|t| t.final_return).sum::<f64>() / n;
    let shortest = tasks.iter().map(|t| t.all_returns.len()).min().unwrap_or(0);
    let average_curve =
        (0..shortest).map(|k| tasks.iter().map(|t| t.all_returns[k]).sum::<f64>() / n).collect();
    ProtocolResult {
        protocol: protocol.to_owned(),
        seed,
        config: cfg.clone(),
        tasks,
        average_return,
        average_curve,
        context_sources: Vec::new(),
    }
}
