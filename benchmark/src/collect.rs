//! `omrl collect`: train one SAC behaviour policy per task and store its checkpoint dumps and
//! actors (docs/dataset.md §2.1–§2.4), in parallel over tasks, resumable per task. SIGTERM or Ctrl-C
//! stops it at the next episode boundary: finished tasks stay written, the ones in flight are
//! dropped (docs/robustness.md §Interruption).

use std::collections::VecDeque;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use omrl_agents::sac::{BehaviourConfig, BehaviourProgress, BehaviourRun, train_behaviour};
use omrl_sim::TaskFamily;

use crate::progress::milestone;
use crate::store::{CheckpointPolicy, Generator, Store, StoreWriter, TaskData};

/// What to collect.
#[derive(Debug, Clone)]
pub struct CollectOptions {
    /// Family registry name.
    pub family: String,
    /// Store directory.
    pub out: PathBuf,
    /// Profile name (or path) the config came from, recorded in the manifest.
    pub profile_name: String,
    /// Behaviour-learner config.
    pub config: BehaviourConfig,
    /// Tasks to collect, ascending; all tasks when `None`.
    pub tasks: Option<Vec<usize>>,
    /// Tasks trained at once.
    pub jobs: usize,
    /// Run seed.
    pub seed: u64,
    /// Draw progress bars (on stderr).
    pub progress: bool,
}

/// What a collection did.
#[derive(Debug, Clone)]
pub struct CollectReport {
    /// Tasks found finished and verified, skipped.
    pub skipped: Vec<usize>,
    /// Tasks trained in this run.
    pub collected: Vec<usize>,
    /// Wall time of this run.
    pub wall: Duration,
}

/// Parses a task list: `all`, `train`, `test`, or comma-separated indices and ranges
/// (`0-3,7,12`), each checked against the family's task count.
pub fn parse_tasks(spec: &str, family: &dyn TaskFamily) -> anyhow::Result<Vec<usize>> {
    let n = family.num_tasks();
    let mut tasks = match spec.trim() {
        "all" => (0..n).collect(),
        "train" => family.split().train,
        "test" => family.split().test,
        list => {
            let mut out = Vec::new();
            for part in list.split(',').map(str::trim) {
                let index = |s: &str| -> anyhow::Result<usize> {
                    s.trim().parse().with_context(|| format!("--tasks: `{s}` is not a task index"))
                };
                let (lo, hi) = match part.split_once('-') {
                    Some((a, b)) => (index(a)?, index(b)?),
                    None => (index(part)?, index(part)?),
                };
                if lo > hi || hi >= n {
                    bail!("--tasks: `{part}` is outside 0..{} ({} has {n} tasks)", n - 1, family.name());
                }
                out.extend(lo..=hi);
            }
            out
        }
    };
    tasks.sort_unstable();
    tasks.dedup();
    Ok(tasks)
}

fn bar_style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template).expect("valid template").progress_chars("=> ")
}

/// The store columns of one behaviour run: checkpoint by checkpoint, the deterministic episodes
/// then the stochastic ones (the reference's `trj_eval*` then `trj_evalsample*` files).
fn task_data(family: &dyn TaskFamily, run: &BehaviourRun) -> TaskData {
    let mut data = TaskData::new(family.obs_dim(), family.action_dim(), family.is_sparse());
    for ckpt in &run.checkpoints {
        for traj in &ckpt.deterministic {
            data.push_episode(traj, ckpt.label as u32, true);
        }
        for traj in &ckpt.stochastic {
            data.push_episode(traj, ckpt.label as u32, false);
        }
    }
    data
}

/// Checks that `data` equals task `task` of `original`, if there is one ([`upgrade`]).
fn same_as_original(original: Option<&Store>, task: usize, data: &TaskData) -> anyhow::Result<()> {
    let Some(original) = original else { return Ok(()) };
    if original.load_task(task)? == *data {
        return Ok(());
    }
    bail!(
        "task {task}: the data this omrl regenerates differs from {}'s, so that store was made by a build whose \
         behaviour learner computes otherwise and cannot be upgraded; collect a new store",
        original.dir().display()
    )
}

/// The actor of every checkpoint of one behaviour run (docs/dataset.md §2.4 "Policy files").
fn task_policies(run: &BehaviourRun) -> Vec<CheckpointPolicy> {
    run.checkpoints
        .iter()
        .map(|c| CheckpointPolicy { label: c.label as u32, layers: c.actor.clone() })
        .collect()
}

/// Runs a collection: skips tasks already finished (and verified) in `out`, trains the others up
/// to `jobs` at a time, and writes each finished task atomically. A signal stops it with an
/// error naming the tasks dropped.
pub fn collect(opts: &CollectOptions) -> anyhow::Result<CollectReport> {
    collect_checked(opts, None)
}

/// `omrl dataset upgrade OLD --out NEW` (docs/dataset.md §2.4 "Versions"): regenerates the
/// schema-1 store `old` into a schema-2 store at `out`, with its behaviour-policy files, by
/// collecting again with `old`'s generator (family, profile name, seed, config). Every task's
/// regenerated data must equal the stored data column for column, else nothing of that task is
/// written and the error says why; the new manifest records `old`'s checksum, so the runs trained
/// on `old` accept `out`. Resumable as a collection is.
pub fn upgrade(old: &Path, out: &Path, jobs: usize, progress: bool) -> anyhow::Result<CollectReport> {
    let store = Store::open(old)?;
    let m = store.manifest();
    if m.schema_version >= 2 {
        bail!("{} already has schema {}: there is nothing to upgrade", old.display(), m.schema_version);
    }
    let config: BehaviourConfig = serde_json::from_value(m.generator.config.clone())
        .with_context(|| format!("{}: field `generator.config` is not a behaviour config", old.display()))?;
    let opts = CollectOptions {
        family: m.family.clone(),
        out: out.to_path_buf(),
        profile_name: m.generator.profile.clone(),
        config,
        tasks: Some(store.tasks()),
        jobs,
        seed: m.generator.seed,
        progress,
    };
    collect_checked(&opts, Some(&store))
}

/// [`collect`]; with `original`, every task's data must equal that store's before it is written
/// ([`upgrade`]).
fn collect_checked(opts: &CollectOptions, original: Option<&Store>) -> anyhow::Result<CollectReport> {
    let _catching = crate::interrupt::catch().context("catching SIGTERM and SIGINT")?;
    let started = Instant::now();
    let family = omrl_sim::family_by_name(&opts.family)?;
    let tasks = opts.tasks.clone().unwrap_or_else(|| (0..family.num_tasks()).collect());
    let generator = Generator {
        profile: opts.profile_name.clone(),
        seed: opts.seed,
        config: serde_json::to_value(&opts.config).expect("serialisable config"),
    };
    let mut writer = StoreWriter::create_or_resume(&opts.out, family.as_ref(), generator)?;
    if let Some(original) = original {
        writer.set_upgraded_from(&original.manifest().data_checksum())?;
    }
    let mut skipped = Vec::new();
    let mut todo = VecDeque::new();
    for &t in &tasks {
        if writer.is_done(t)? { skipped.push(t) } else { todo.push_back(t) }
    }
    let steps_per_task = opts.config.schedule.num_train_steps as u64;
    let multi = MultiProgress::with_draw_target(if opts.progress {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    let overall = multi.add(ProgressBar::new(steps_per_task * todo.len() as u64));
    overall.set_style(bar_style(
        "{prefix:>12} [{bar:30}] {percent:>3}% {msg} · elapsed {elapsed_precise} · ETA {eta_precise}",
    ));
    overall.set_prefix(opts.family.clone());
    overall.set_message(format!("0/{} tasks", todo.len()));

    let queue = Mutex::new(todo);
    let writer = Mutex::new(&mut writer);
    let failed = AtomicBool::new(false);
    let collected = Mutex::new(Vec::new());
    let errors: Mutex<Vec<anyhow::Error>> = Mutex::new(Vec::new());
    let dropped = Mutex::new(Vec::new());
    let total = queue.lock().expect("unpoisoned").len();
    let workers = opts.jobs.clamp(1, total.max(1));
    // One job on the calling thread, several each on a pool of its own (docs/determinism.md §Threads).
    let job = || {
        while !failed.load(Ordering::Relaxed) && !crate::interrupt::requested() {
            let Some(task) = queue.lock().expect("unpoisoned").pop_front() else { break };
            let bar = multi.insert_before(&overall, ProgressBar::new(steps_per_task));
            bar.set_style(bar_style("{prefix:>12} [{bar:30}] {pos}/{len} steps {msg} · ETA {eta}"));
            bar.set_prefix(format!("task {task}"));
            let mut last = 0u64;
            let mut on_progress = |p: &BehaviourProgress| {
                let pos = p.steps_done as u64;
                bar.set_position(pos);
                overall.inc(pos.saturating_sub(last));
                last = pos;
                if let Some(r) = p.last_mean_stochastic_return {
                    bar.set_message(format!("return {r:.2}"));
                }
                if crate::interrupt::requested() { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
            };
            let run = train_behaviour(family.as_ref(), task, &opts.config, opts.seed, &mut on_progress);
            let Some(run) = run else {
                bar.finish_and_clear();
                dropped.lock().expect("unpoisoned").push(task);
                break;
            };
            let result = if run.checkpoints.is_empty() {
                Err(anyhow::anyhow!(
                    "task {task}: the schedule took no checkpoint (schedule.num_train_steps must exceed \
                     schedule.num_seed_steps by more than one episode); nothing was written"
                ))
            } else {
                let data = task_data(family.as_ref(), &run);
                let policies = task_policies(&run);
                same_as_original(original, task, &data).and_then(|()| {
                    let mut writer = writer.lock().expect("unpoisoned");
                    writer.write_task(task, &data, &policies).map_err(anyhow::Error::from)
                })
            };
            bar.finish_and_clear();
            match result {
                Ok(()) => {
                    let mut done = collected.lock().expect("unpoisoned");
                    done.push(task);
                    overall.set_message(format!("{}/{total} tasks", done.len()));
                    milestone(
                        opts.progress,
                        &format!("{}: task {task} written ({}/{total})", opts.family, done.len()),
                    );
                }
                Err(e) => {
                    failed.store(true, Ordering::Relaxed);
                    errors.lock().expect("unpoisoned").push(e);
                }
            }
        }
    };
    omrl_kernels::pool::run_workers(workers, job);
    overall.finish();
    if let Some(e) = errors.into_inner().expect("unpoisoned").into_iter().next() {
        return Err(e);
    }
    let mut collected = collected.into_inner().expect("unpoisoned");
    collected.sort_unstable();
    if crate::interrupt::requested() {
        let mut dropped = dropped.into_inner().expect("unpoisoned");
        dropped.sort_unstable();
        let list = |t: &[usize]| t.iter().map(usize::to_string).collect::<Vec<_>>().join(", ");
        bail!(
            "interrupted by a signal: tasks [{}] were written to {} this time, tasks in flight [{}] were dropped; run \
             the same command to collect the rest",
            list(&collected),
            opts.out.display(),
            list(&dropped)
        );
    }
    Ok(CollectReport { skipped, collected, wall: started.elapsed() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use omrl_sim::point_robot::PointRobot;

    #[test]
    fn task_lists() {
        let f = PointRobot::dense();
        assert_eq!(parse_tasks("0-3, 7,2", &f).unwrap(), vec![0, 1, 2, 3, 7]);
        assert_eq!(parse_tasks("test", &f).unwrap().len(), 10);
        assert_eq!(parse_tasks("all", &f).unwrap().len(), 40);
        assert!(format!("{:#}", parse_tasks("38-40", &f).unwrap_err()).contains("38-40"));
        assert!(format!("{:#}", parse_tasks("x", &f).unwrap_err()).contains("`x`"));
    }
}
