//! The outer loop of offline meta-training (docs/backbone.md §3.5): iterations of training
//! steps, an evaluation under the three protocols every `eval_every` iterations (docs/protocols.md §4.1), and a
//! checkpoint after every iteration, from which `--resume` continues with the same bits. A
//! method's pre-training saves itself as it goes (`pretrain-save/`) and is checkpointed before
//! the first iteration, and a signal stops either loop at the next step with a save of the work
//! so far (docs/robustness.md §Interruption).
//!
//! Random streams, all under the run seed and the same for every method: `train/init` (weights),
//! `train/step/<k>` for global
//! training step k, and `train/eval/<iteration>` for the seed of that iteration's evaluation
//! (`omrl eval`: `train/eval-command`).

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use omrl_agents::backbone::StepStats;
use omrl_agents::backbone::{
    CheckpointError, MetaLearner, PretrainError, PretrainSaves, PretrainState, Pretraining, load_learner,
    save_learner,
};
use omrl_agents::methods::{MethodSpec, method_by_name};
use omrl_agents::protocol::{Protocol, ProtocolResult};
use omrl_sim::seeding::stream;
use rand::RngCore;
use serde::{Deserialize, Serialize};

use super::checksums;
use super::inputs::{RunInputs, open_inputs};
use super::protocol::{TestProtocol, evaluate_protocol};
use super::record::{IterationEval, IterationRecord, ProtocolSummary, progress_csv, progress_jsonl};
use super::spec::{
    CHECKPOINT, PRETRAIN_FILE, PRETRAIN_SAVE, PROGRESS_CSV, PROGRESS_JSONL, RUN_FILE, RUN_SCHEMA_VERSION,
    RunSpec,
};
use crate::atomic::write_atomic;
use crate::lock::{DirLock, is_bookkeeping};
use crate::profile::Profile;
use crate::progress::milestone;
use crate::provenance::{GIT_REVISION, OMRL_VERSION};
use crate::store::Store;

/// What `omrl train` was asked to do.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Dataset store directory.
    pub data: PathBuf,
    /// The family the caller expects the store to hold (`--env`), if given.
    pub family: Option<String>,
    /// Method name.
    pub method: String,
    /// Run seed.
    pub seed: u64,
    /// Profile name or path.
    pub profile: String,
    /// Run directory.
    pub out: PathBuf,
    /// Continue an existing run.
    pub resume: bool,
    /// Stop after this many iterations in total (the rest stays for a later `--resume`).
    pub max_iterations: Option<usize>,
    /// Show a progress bar.
    pub progress: bool,
}

/// The trainer's state saved beside the learner in every checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrainerState {
    iterations_done: usize,
    records: Vec<IterationRecord>,
    /// The iteration a signal stopped: absent in the checkpoint of a finished iteration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    partial: Option<PartialIteration>,
}

/// How far an interrupted iteration got: its steps done (all of them when the signal came
/// during its evaluation), its first step's diagnostics and its training time so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialIteration {
    steps_done: usize,
    first: StepStats,
    train_time_s: f64,
}

/// A signal stopped training (docs/robustness.md §Interruption); the checkpoint it wrote
/// continues with the same bits.
#[derive(Debug, Clone, thiserror::Error)]
#[error(
    "interrupted by a signal after training step {step} (iteration {iteration} of {planned}); the checkpoint in \
     {run} keeps it: run the same command (omrl train with --resume) to continue with the same bits"
)]
pub struct Interrupted {
    /// Global training steps done.
    pub step: u64,
    /// The iteration it was in (1-based).
    pub iteration: usize,
    /// Iterations planned.
    pub planned: usize,
    /// The run directory.
    pub run: String,
}

const TRAINER_STATE: &str = "trainer.json";

/// How a run ended.
#[derive(Debug, Clone)]
pub struct TrainReport {
    /// Iterations finished (in total, over all sittings).
    pub iterations_done: usize,
    /// Iterations the config asks for.
    pub iterations_planned: usize,
    /// Every iteration's record.
    pub records: Vec<IterationRecord>,
}

/// Loads the latest checkpoint of `run`, restoring an interrupted checkpoint swap first. The
/// checkpoint of an interrupted iteration holds the learner at the step the signal stopped,
/// and says so on stderr.
pub fn load_checkpoint(
    run: &Path,
    spec: &RunSpec,
) -> anyhow::Result<Option<(MetaLearner, Vec<IterationRecord>)>> {
    Ok(load_state(run, spec)?.map(|(learner, state)| {
        if let Some(p) = &state.partial {
            eprintln!(
                "note: the checkpoint of {} is {} steps into iteration {} (training was interrupted)",
                run.display(),
                p.steps_done,
                state.iterations_done + 1
            );
        }
        (learner, state.records)
    }))
}

/// The learner and trainer state of `run`'s latest checkpoint, checked for consistency.
fn load_state(run: &Path, spec: &RunSpec) -> anyhow::Result<Option<(MetaLearner, TrainerState)>> {
    let Some(dir) = restore_swap(run, CHECKPOINT)? else { return Ok(None) };
    let path = dir.join(TRAINER_STATE);
    let text = crate::bounded::read_text(&path).with_context(|| format!("reading {}", path.display()))?;
    let state: TrainerState =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let learner = load_learner(&dir, method_by_name(&spec.method)?, &spec.config)?;
    let steps_per = spec.config.num_train_steps_per_itr;
    let partial = state.partial.as_ref().map_or(0, |p| p.steps_done);
    let expected = (state.iterations_done * steps_per + partial) as u64;
    if learner.steps() != expected || state.records.len() != state.iterations_done || partial > steps_per {
        bail!(
            "checkpoint {} is inconsistent: {} steps for {} iterations and {partial} steps",
            dir.display(),
            learner.steps(),
            state.iterations_done
        );
    }
    Ok(Some((learner, state)))
}

/// Makes `run/<name>` anew, atomically: `write` fills `<name>.tmp`, whose checksums are then
/// written and flushed, and which replaces `<name>`; the old one is `<name>.old` in between, which
/// [`restore_swap`] puts back if the swap was cut short.
fn publish_dir(
    run: &Path,
    name: &str,
    write: &mut dyn FnMut(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let tmp = run.join(format!("{name}.tmp"));
    let dir = run.join(name);
    let old = run.join(format!("{name}.old"));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
    }
    fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    write(&tmp)?;
    checksums::write(&tmp)?;
    sync_dir(&tmp).with_context(|| format!("flushing {}", tmp.display()))?;
    if dir.exists() {
        fs::rename(&dir, &old).with_context(|| format!("moving {} aside", dir.display()))?;
    }
    fs::rename(&tmp, &dir).with_context(|| format!("publishing {}", dir.display()))?;
    if old.exists() {
        fs::remove_dir_all(&old).with_context(|| format!("removing {}", old.display()))?;
    }
    Ok(())
}

/// `run/<name>` as [`publish_dir`] left it, after putting back the old directory of a swap that
/// was cut short, checksums verified; `None` when there is none.
fn restore_swap(run: &Path, name: &str) -> anyhow::Result<Option<PathBuf>> {
    let dir = run.join(name);
    let old = run.join(format!("{name}.old"));
    if !dir.exists() && old.exists() {
        fs::rename(&old, &dir).with_context(|| format!("restoring {}", old.display()))?;
    }
    if !dir.exists() {
        return Ok(None);
    }
    if !checksums::verify(&dir)? {
        eprintln!(
            "warning: {} has no {} (an omrl before checksums wrote it), so it is loaded unverified",
            dir.display(),
            checksums::CHECKSUMS
        );
    }
    Ok(Some(dir))
}

/// Writes the checkpoint atomically (a complete new directory replaces the old one), then the
/// progress files from the same records.
fn save_checkpoint(
    run: &Path,
    learner: &MetaLearner,
    records: &[IterationRecord],
    partial: Option<PartialIteration>,
) -> anyhow::Result<()> {
    publish_dir(run, CHECKPOINT, &mut |tmp| {
        save_learner(learner, tmp)?;
        let state = TrainerState {
            iterations_done: records.len(),
            records: records.to_vec(),
            partial: partial.clone(),
        };
        let json = serde_json::to_vec_pretty(&state)?;
        fs::write(tmp.join(TRAINER_STATE), json).with_context(|| format!("writing {}", tmp.display()))
    })?;
    write_atomic(&run.join(PROGRESS_CSV), progress_csv(records, learner.spec().logs).as_bytes())
        .with_context(|| format!("writing {}", run.join(PROGRESS_CSV).display()))?;
    write_atomic(&run.join(PROGRESS_JSONL), progress_jsonl(records).as_bytes())
        .with_context(|| format!("writing {}", run.join(PROGRESS_JSONL).display()))?;
    Ok(())
}

/// Flushes a directory's files to disk so a rename publishes complete files.
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    for entry in fs::read_dir(dir)? {
        fs::File::open(entry?.path())?.sync_all()?;
    }
    Ok(())
}

/// The seed `omrl eval` (and `omrl reproduce`) score a finished run with by default: the stream
/// `train/eval-command` under the run seed.
pub fn eval_command_seed(spec: &RunSpec) -> u64 {
    stream(spec.seed, &["train", "eval-command"]).next_u64()
}

/// Writes an evaluation result atomically to `RUN/eval/<file_name>` and returns the path.
pub fn save_eval(run: &Path, file_name: &str, result: &ProtocolResult) -> anyhow::Result<PathBuf> {
    let dir = run.join(super::spec::EVAL_DIR);
    fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(file_name);
    write_atomic(&path, serde_json::to_string_pretty(result)?.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// The evaluation of one iteration: the three protocols on the test tasks, in the reference's
/// order (docs/protocols.md §4.1).
fn evaluate_iteration(
    learner: &MetaLearner,
    inputs: &RunInputs,
    spec: &RunSpec,
    it: usize,
) -> anyhow::Result<IterationEval> {
    let seed = stream(spec.seed, &["train", "eval", &it.to_string()]).next_u64();
    let policy = learner.eval_policy();
    let run = |p: Protocol| -> anyhow::Result<ProtocolSummary> {
        Ok(ProtocolSummary::from(&evaluate_protocol(
            &policy,
            inputs,
            spec,
            TestProtocol::Reference(p),
            &inputs.data.test_tasks,
            seed,
        )?))
    };
    Ok(IterationEval {
        online: run(Protocol::Online)?,
        offline: run(Protocol::Offline)?,
        np: run(Protocol::Np)?,
    })
}

/// `omrl train`: starts or resumes a run and trains until the config's iteration count (or
/// `max_iterations`; 0 stops after the method's pre-training and its checkpoint). SIGTERM or
/// Ctrl-C stops it at the next step with a checkpoint and an [`Interrupted`] error.
pub fn train(opts: &TrainOptions) -> anyhow::Result<TrainReport> {
    let _catching = crate::interrupt::catch().context("catching SIGTERM and SIGINT")?;
    if crate::interrupt::requested() {
        bail!("not starting {}: a signal asked omrl to stop", opts.out.display());
    }
    train_until(opts, &mut |_| crate::interrupt::requested())
}

/// [`train`], stopped as a signal stops it when `stop(steps done)`, asked after every training
/// step and after every iteration, returns true.
pub fn train_until(opts: &TrainOptions, stop: &mut dyn FnMut(u64) -> bool) -> anyhow::Result<TrainReport> {
    let method: &'static MethodSpec = method_by_name(&opts.method)?;
    let store = Store::open(&opts.data)?;
    let m = store.manifest();
    if let Some(f) = &opts.family
        && f != &m.family
    {
        bail!("--env {f}, but dataset {} holds `{}`", opts.data.display(), m.family);
    }
    let profile = Profile::load(&opts.profile)?;
    let config = method
        .configured(&profile.meta_config(&m.family)?)
        .map_err(|e| anyhow::anyhow!("train config of {} for {}: {e}", m.family, method.name))?;
    let inputs = open_inputs(&store, &config)?;
    let mut spec = RunSpec {
        schema_version: RUN_SCHEMA_VERSION,
        family: m.family.clone(),
        method: opts.method.clone(),
        seed: opts.seed,
        profile: opts.profile.clone(),
        protocol: profile.protocol_config(&m.family)?,
        trainer: profile.trainer.clone(),
        config,
        data_dir: opts.data.display().to_string(),
        data_checksum: m.data_checksum(),
        data_profile: m.generator.profile.clone(),
        data: inputs.data.summary.clone(),
        omrl_version: OMRL_VERSION.to_owned(),
        git_revision: GIT_REVISION.to_owned(),
    };
    if inputs.data.train.len() < spec.config.meta_batch {
        bail!(
            "dataset {} has {} train tasks, fewer than meta_batch = {}",
            opts.data.display(),
            inputs.data.train.len(),
            spec.config.meta_batch
        );
    }
    let run = &opts.out;
    let _lock = lock_run(run, opts.resume)?;
    let saved = if opts.resume && run.join(RUN_FILE).exists() {
        let saved = RunSpec::read(run)?;
        if m.identifies(&saved.data_checksum, &saved.omrl_version, &saved.git_revision) {
            // The same data, recorded the way the run's build did (docs/dataset.md §2.4 "Which
            // data a run used").
            spec.data_checksum = saved.data_checksum.clone();
        } else {
            bail!(
                "{} was trained on other data (its data_checksum {}, the store {} holds {}); \
                 collect that data again, or use a new --out",
                run.join(RUN_FILE).display(),
                saved.data_checksum,
                opts.data.display(),
                m.data_checksum()
            );
        }
        if !saved.same_run(&spec) {
            bail!(
                "{} describes a different run (family, method, seed or profile configs differ); use a new --out",
                run.join(RUN_FILE).display()
            );
        }
        load_state(run, &saved)?
    } else {
        let path = run.join(RUN_FILE);
        write_atomic(&path, serde_json::to_string_pretty(&spec)?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        None
    };
    let (mut learner, mut records, mut partial) = match saved {
        Some((learner, state)) => (learner, state.records, state.partial),
        None => {
            let learner = fresh_learner(method, &spec, &inputs, run, opts.progress, stop)?;
            if method.pretrains {
                save_checkpoint(run, &learner, &[], None)?;
            }
            (learner, Vec::new(), None)
        }
    };
    // The checkpoint holds the pre-trained networks from here on.
    let save = run.join(PRETRAIN_SAVE);
    if save.exists() {
        fs::remove_dir_all(&save).with_context(|| format!("removing {}", save.display()))?;
    }

    let planned = spec.config.num_iterations;
    let stop_at = opts.max_iterations.map_or(planned, |m| m.min(planned));
    let steps_per = spec.config.num_train_steps_per_itr;
    let resumed_steps = records.len() * steps_per + partial.as_ref().map_or(0, |p| p.steps_done);
    let bar = progress_bar(opts.progress, (planned * steps_per) as u64, resumed_steps);
    let interrupted = |learner: &MetaLearner, it: usize| Interrupted {
        step: learner.steps(),
        iteration: it + 1,
        planned,
        run: run.display().to_string(),
    };
    for it in records.len()..stop_at {
        bar.set_message(last_eval_message(it, planned, &records));
        let (steps_before, mut first, time_before) =
            partial.take().map_or((0, None, 0.0), |p| (p.steps_done, Some(p.first), p.train_time_s));
        let start = Instant::now();
        for k in steps_before..steps_per {
            let global = learner.steps();
            let mut rng = stream(spec.seed, &["train", "step", &global.to_string()]);
            let stats = learner.train_step(&inputs.data.train, &mut rng, k == 0);
            first = first.or(stats);
            bar.inc(1);
            if stop(learner.steps()) {
                let partial = PartialIteration {
                    steps_done: k + 1,
                    first: first.expect("the first step of an iteration returns its stats"),
                    train_time_s: time_before + start.elapsed().as_secs_f64(),
                };
                save_checkpoint(run, &learner, &records, Some(partial))?;
                bar.abandon();
                return Err(interrupted(&learner, it).into());
            }
        }
        let train_time_s = time_before + start.elapsed().as_secs_f64();
        let start = Instant::now();
        let due = (it + 1) % spec.trainer.eval_every == 0 || it + 1 == planned;
        let eval = if due { Some(evaluate_iteration(&learner, &inputs, &spec, it)?) } else { None };
        records.push(IterationRecord {
            epoch: it,
            train_steps: learner.steps(),
            stats: first.expect("the first step of an iteration returns its stats"),
            eval,
            train_time_s,
            eval_time_s: start.elapsed().as_secs_f64(),
        });
        save_checkpoint(run, &learner, &records, None)?;
        let line = format!("{}: {train_time_s:.1} s training", last_eval_message(it + 1, planned, &records));
        milestone(opts.progress, &format!("{}: {line}", run.display()));
        if it + 1 < stop_at && stop(learner.steps()) {
            bar.abandon();
            return Err(interrupted(&learner, it + 1).into());
        }
    }
    bar.finish_with_message(last_eval_message(records.len(), planned, &records));
    Ok(TrainReport { iterations_done: records.len(), iterations_planned: planned, records })
}

/// Creates the run directory `run` if needed and locks it (docs/robustness.md §Writers). A
/// directory with files of its own must be a run being resumed: without `--resume` that is an
/// error, and so is `--resume` of a directory that holds no `run.json`.
fn lock_run(run: &Path, resume: bool) -> anyhow::Result<DirLock> {
    if run.exists() && !run.is_dir() {
        bail!("--out {} exists and is not a directory; give a directory for the run", run.display());
    }
    let own_files = |dir: &Path| -> anyhow::Result<Vec<String>> {
        let entries = fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))?;
        let names = entries.flatten().map(|e| e.file_name().to_string_lossy().into_owned());
        Ok(names.filter(|n| !is_bookkeeping(n)).collect())
    };
    if run.exists() {
        let files = own_files(run)?;
        if !files.is_empty() && !resume {
            bail!(
                "run directory {} is not empty; pass --resume to continue it, or choose a new --out",
                run.display()
            );
        }
        if !files.is_empty() && !run.join(RUN_FILE).exists() {
            bail!(
                "--resume: {} holds files ({}) but no {RUN_FILE}, so it is not a run omrl can continue; choose a \
                 new --out",
                run.display(),
                files.join(", ")
            );
        }
    }
    fs::create_dir_all(run).with_context(|| format!("creating the run directory {}", run.display()))?;
    DirLock::acquire(run, "the run directory").with_context(|| format!("locking {}", run.display()))
}

/// A new learner (weights from `train/init`) after the method's pre-training on the train tasks
/// (stream `train/pretrain`; nothing for most methods), whose stage summaries and wall time go to
/// `pretrain.json` in the run directory (docs/methods.md §8: reported apart from
/// meta-training). The pre-training saves itself in `PRETRAIN_SAVE` as it goes and continues from
/// the save it finds there; `stop` is asked at every point where it can stop (with `0` steps),
/// and a stop leaves the save for `--resume` (docs/robustness.md §Interruption). A method whose
/// `pretrains` says otherwise than its stages is refused.
fn fresh_learner(
    method: &'static MethodSpec,
    spec: &RunSpec,
    inputs: &RunInputs,
    run: &Path,
    progress: bool,
    stop: &mut dyn FnMut(u64) -> bool,
) -> anyhow::Result<MetaLearner> {
    let mut learner =
        MetaLearner::new(method, &spec.config, inputs.layout, &mut stream(spec.seed, &["train", "init"]));
    let bar = if progress { ProgressBar::new(0) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} pre-training {msg} [{wide_bar}] {pos}/{len} {per_sec} ETA {eta}",
        )
        .expect("a valid template"),
    );
    let resumed = match restore_swap(run, PRETRAIN_SAVE)? {
        Some(dir) => {
            let state = PretrainState::read(&dir)?;
            milestone(
                progress,
                &format!(
                    "{}: pre-training resumes at step {} of stage {}",
                    run.display(),
                    state.done,
                    state.stage
                ),
            );
            Some((state, dir))
        }
        None => None,
    };
    let mut report = |stage: &str, done: usize, total: usize| {
        if bar.length() != Some(total as u64) || bar.message() != stage {
            bar.set_message(stage.to_owned());
            bar.set_length(total as u64);
            bar.reset();
        }
        bar.set_position(done as u64);
    };
    let mut saves = RunPretrainSaves { run, stop };
    let mut pretraining = Pretraining::new(&mut report, Some(&mut saves), resumed);
    let result = learner.pretrain(
        &inputs.data.train,
        &mut stream(spec.seed, &["train", "pretrain"]),
        &mut pretraining,
    );
    let (stages, wall_time_s) = (pretraining.stages().to_vec(), pretraining.wall_time_s());
    drop(pretraining);
    bar.finish_and_clear();
    match result {
        Ok(()) => {}
        Err(e @ PretrainError::Interrupted { .. }) => {
            return Err(anyhow::Error::new(e).context(format!(
                "{}: the save in {} keeps the pre-training: run the same command (omrl train with --resume) to \
                 continue with the same bits",
                run.display(),
                run.join(PRETRAIN_SAVE).display()
            )));
        }
        Err(e) => return Err(e.into()),
    }
    if method.pretrains == stages.is_empty() {
        bail!(
            "method `{}` is registered with pretrains = {} but its pre-training ran {} stages; its MethodSpec \
             must say whether it pre-trains",
            method.name,
            method.pretrains,
            stages.len()
        );
    }
    for s in &stages {
        let measures: String = s.measures.iter().map(|(k, v)| format!(", {k} {v:.4}")).collect();
        let line = format!(
            "{} pre-training {}: {} steps, loss {:.4} → {:.4}{measures}",
            run.display(),
            s.name,
            s.steps,
            s.first_loss,
            s.last_loss
        );
        milestone(progress, &line);
    }
    if !stages.is_empty() {
        let report = serde_json::json!({ "stages": stages, "wall_time_s": wall_time_s });
        let path = run.join(PRETRAIN_FILE);
        write_atomic(&path, serde_json::to_string_pretty(&report)?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(learner)
}

/// A run's pre-training saves: `run/PRETRAIN_SAVE`, published atomically with checksums as the
/// checkpoint is, and the run's stop question.
struct RunPretrainSaves<'a> {
    run: &'a Path,
    stop: &'a mut dyn FnMut(u64) -> bool,
}

impl PretrainSaves for RunPretrainSaves<'_> {
    fn save(
        &mut self,
        write: &mut dyn FnMut(&Path) -> Result<(), CheckpointError>,
    ) -> Result<(), CheckpointError> {
        publish_dir(self.run, PRETRAIN_SAVE, &mut |dir| Ok(write(dir)?)).map_err(|e| CheckpointError {
            path: self.run.join(PRETRAIN_SAVE).display().to_string(),
            problem: format!("{e:#}"),
        })
    }

    fn stop_requested(&mut self) -> bool {
        (self.stop)(0)
    }
}

/// An indicatif bar over training steps, hidden when not wanted.
fn progress_bar(show: bool, total: u64, done: usize) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{wide_bar}] {pos}/{len} steps {per_sec} ETA {eta} {msg}",
        )
        .expect("a valid template"),
    );
    bar.set_position(done as u64);
    bar.reset_eta();
    bar
}

/// `iteration k/N · online … offline … np …` from the latest evaluated record.
fn last_eval_message(it: usize, planned: usize, records: &[IterationRecord]) -> String {
    let last = records.iter().rev().find_map(|r| r.eval.as_ref());
    let eval = last.map_or(String::new(), |e| {
        format!(
            " · online {:.2} offline {:.2} np {:.2}",
            e.online.average_return, e.offline.average_return, e.np.average_return
        )
    });
    format!("iteration {it}/{planned}{eval}")
}
