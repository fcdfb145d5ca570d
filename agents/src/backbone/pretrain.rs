//! A method's pre-training (CORRO's CVAE and InfoNCE stages, BOReL's VAE): its stage summaries,
//! and the saves that let a stopped pre-training continue with the same bits
//! (docs/robustness.md §Interruption).
//!
//! A method runs its stages as loops over steps, and at the points where its loop can stop it
//! asks [`Pretraining::save_due`]; when a save is due it calls [`Pretraining::save`] with its
//! stage's progress ([`StageCursor`]), the stage's optimiser, the pre-training's random stream
//! and a writer of its networks. The runner keeps the saves ([`PretrainSaves`]) and, on resume,
//! hands the last one back: [`crate::backbone::MetaLearner::pretrain`] then restores the
//! method's networks and the stream's position, finished stages are skipped, and the stage
//! under way continues from its saved step, so the result is that of a pre-training that never
//! stopped. Saving reads the state and draws nothing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::optim::ModuleOptimizer;
use omrl_sim::seeding::StreamRng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::persist::{CheckpointError, load_optimizer, save_optimizer};

/// One stage of a method's pre-training (reported apart from the meta-training steps): its name,
/// Adam steps, its loss averaged over the first and the last tenth of the steps, and the
/// diagnostics the method logs for the stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PretrainStage {
    /// Stage name (`cvae`, `infonce`, …).
    pub name: String,
    /// Adam steps taken.
    pub steps: usize,
    /// Mean loss over the first tenth of the steps.
    pub first_loss: f64,
    /// Mean loss over the last tenth of the steps.
    pub last_loss: f64,
    /// Named diagnostics of the stage, as the method defines them (CORRO's negative gaps and
    /// representation scale, docs/corro.md); empty for most stages.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub measures: BTreeMap<String, f64>,
}

impl PretrainStage {
    /// The stage summary of per-step `losses` (non-empty).
    pub fn of(name: &str, losses: &[f64]) -> Self {
        let tenth = losses.len().div_ceil(10).max(1);
        let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
        Self {
            name: name.to_owned(),
            steps: losses.len(),
            first_loss: mean(&losses[..tenth]),
            last_loss: mean(&losses[losses.len() - tenth..]),
            measures: BTreeMap::new(),
        }
    }
}

/// Reports pre-training progress: `(stage, steps done, steps in the stage)`.
pub type PretrainProgress<'a> = dyn FnMut(&str, usize, usize) + 'a;

/// Where the runner keeps a pre-training's saves.
pub trait PretrainSaves {
    /// Makes a new save: `write` fills a fresh directory, which then replaces the last save
    /// atomically (a save is whole or absent, never half written).
    fn save(
        &mut self,
        write: &mut dyn FnMut(&Path) -> Result<(), CheckpointError>,
    ) -> Result<(), CheckpointError>;

    /// Whether a signal asked the run to stop (asked once at every point where a stage can stop).
    fn stop_requested(&mut self) -> bool;
}

/// A stopped pre-training, or one whose save failed.
#[derive(Debug, thiserror::Error)]
pub enum PretrainError {
    /// A signal stopped it after `done` steps of `stage`, with a save to continue from.
    #[error(
        "pre-training stopped by a signal after {done} steps of stage `{stage}`, with a save to continue from"
    )]
    Interrupted {
        /// The stage under way.
        stage: String,
        /// Its steps done.
        done: usize,
    },
    /// Writing or reading a save failed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
}

/// The state of a pre-training at a save, beside the method's networks and the stage's
/// optimiser (`state.json` in the save's directory).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PretrainState {
    /// The stages finished before the one under way, in order.
    pub finished: Vec<PretrainStage>,
    /// The stage under way.
    pub stage: String,
    /// Its steps (or the method's unit, e.g. BOReL's epochs) done.
    pub done: usize,
    /// Its per-step losses so far.
    pub losses: Vec<f64>,
    /// The method's other per-step records of the stage (CORRO's negative gaps).
    pub extra: serde_json::Value,
    /// The ChaCha8 word position of the pre-training's random stream, in decimal.
    pub rng_word_pos: String,
    /// Wall time of the pre-training so far over all sittings (seconds; provenance only).
    pub wall_time_s: f64,
}

const STATE_FILE: &str = "state.json";
const OPTIMIZER_FILE: &str = "pretrain-optimizer.bpk";

impl PretrainState {
    /// Reads the state of the save in `dir`.
    pub fn read(dir: &Path) -> Result<Self, CheckpointError> {
        let path = dir.join(STATE_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| CheckpointError::new(&path, e))?;
        serde_json::from_str(&text).map_err(|e| CheckpointError::new(&path, e))
    }

    /// The stream position to restore.
    pub fn word_pos(&self, dir: &Path) -> Result<u128, CheckpointError> {
        self.rng_word_pos
            .parse()
            .map_err(|e| CheckpointError::new(&dir.join(STATE_FILE), format!("rng_word_pos: {e}")))
    }
}

/// A stage's progress: its steps done, their losses and the method's other records, fresh or
/// from a save.
#[derive(Debug, Clone, PartialEq)]
pub struct StageCursor<X> {
    /// Steps (or the method's unit) done.
    pub done: usize,
    /// Per-step losses.
    pub losses: Vec<f64>,
    /// Other per-step records.
    pub extra: Vec<X>,
}

/// One pre-training: progress reports, the saves, the save it resumes from and the stages
/// finished so far.
pub struct Pretraining<'a> {
    progress: &'a mut PretrainProgress<'a>,
    saves: Option<&'a mut dyn PretrainSaves>,
    resumed: Option<(PretrainState, PathBuf)>,
    finished: Vec<PretrainStage>,
    wall_time_before: f64,
    start: std::time::Instant,
    /// Whether the last [`Self::save_due`] found a stop requested.
    stopping: bool,
}

impl<'a> Pretraining<'a> {
    /// A pre-training that reports to `progress`, saves to `saves` and continues from the save
    /// in `resumed` (its directory), if any.
    pub fn new(
        progress: &'a mut PretrainProgress<'a>,
        saves: Option<&'a mut dyn PretrainSaves>,
        resumed: Option<(PretrainState, PathBuf)>,
    ) -> Self {
        let finished = resumed.as_ref().map_or_else(Vec::new, |(s, _)| s.finished.clone());
        let wall_time_before = resumed.as_ref().map_or(0.0, |(s, _)| s.wall_time_s);
        Self {
            progress,
            saves,
            resumed,
            finished,
            wall_time_before,
            start: std::time::Instant::now(),
            stopping: false,
        }
    }

    /// The save this pre-training continues from and its directory.
    pub fn resumed(&self) -> Option<(&PretrainState, &Path)> {
        self.resumed.as_ref().map(|(s, d)| (s, d.as_path()))
    }

    /// Whether `stage` finished before the save this pre-training continues from.
    pub fn finished(&self, stage: &str) -> bool {
        self.finished.iter().any(|s| s.name == stage)
    }

    /// The start of `stage`: where the save left it (its optimiser state loaded into `optim`),
    /// or nothing done.
    pub fn begin<X: DeserializeOwned>(
        &mut self,
        stage: &str,
        optim: &mut ModuleOptimizer,
    ) -> Result<StageCursor<X>, CheckpointError> {
        match &self.resumed {
            Some((s, dir)) if s.stage == stage => {
                *optim = load_optimizer(optim.clone(), &dir.join(OPTIMIZER_FILE))?;
                let extra = serde_json::from_value(s.extra.clone())
                    .map_err(|e| CheckpointError::new(&dir.join(STATE_FILE), format!("extra: {e}")))?;
                Ok(StageCursor { done: s.done, losses: s.losses.clone(), extra })
            }
            _ => Ok(StageCursor { done: 0, losses: Vec::new(), extra: Vec::new() }),
        }
    }

    /// Reports `done` of `total` steps of `stage`.
    pub fn report(&mut self, stage: &str, done: usize, total: usize) {
        (self.progress)(stage, done, total);
    }

    /// Whether to save after `done` units: every `every` units, and at once when a signal asked
    /// the run to stop. Never without saves.
    pub fn save_due(&mut self, done: usize, every: usize) -> bool {
        let Some(saves) = &mut self.saves else { return false };
        self.stopping = saves.stop_requested();
        self.stopping || done.is_multiple_of(every)
    }

    /// Saves the pre-training with `stage` at `cursor`: the state, `optim` and the networks
    /// `networks` writes; then, if the last [`Self::save_due`] found that a signal asked to stop,
    /// returns [`PretrainError::Interrupted`].
    pub fn save<X: Serialize>(
        &mut self,
        stage: &str,
        cursor: &StageCursor<X>,
        optim: &ModuleOptimizer,
        rng: &StreamRng,
        networks: &mut dyn FnMut(&Path) -> Result<(), CheckpointError>,
    ) -> Result<(), PretrainError> {
        let wall_time_s = self.wall_time_s();
        let Some(saves) = &mut self.saves else { return Ok(()) };
        let state = PretrainState {
            finished: self.finished.clone(),
            stage: stage.to_owned(),
            done: cursor.done,
            losses: cursor.losses.clone(),
            extra: serde_json::to_value(&cursor.extra).expect("a stage's records serialise"),
            rng_word_pos: rng.get_word_pos().to_string(),
            wall_time_s,
        };
        saves.save(&mut |dir| {
            networks(dir)?;
            save_optimizer(optim, &dir.join(OPTIMIZER_FILE))?;
            let path = dir.join(STATE_FILE);
            let json = serde_json::to_vec_pretty(&state).expect("the state serialises");
            std::fs::write(&path, json).map_err(|e| CheckpointError::new(&path, e))
        })?;
        if self.stopping {
            return Err(PretrainError::Interrupted { stage: stage.to_owned(), done: cursor.done });
        }
        Ok(())
    }

    /// Records a finished stage.
    pub fn finish(&mut self, stage: PretrainStage) {
        self.finished.push(stage);
    }

    /// The summaries of every finished stage, in order.
    pub fn stages(&self) -> &[PretrainStage] {
        &self.finished
    }

    /// Wall time of the pre-training over all sittings (seconds).
    pub fn wall_time_s(&self) -> f64 {
        self.wall_time_before + self.start.elapsed().as_secs_f64()
    }
}

/// Saves in a directory for the tests of the methods' pre-training.
#[cfg(test)]
pub(crate) mod testing {
    use std::path::{Path, PathBuf};

    use omrl_sim::seeding::StreamRng;

    use super::{CheckpointError, PretrainError, PretrainSaves, PretrainStage, PretrainState, Pretraining};
    use crate::backbone::{MetaLearner, TaskBuffer};

    /// Every progress report of a pre-training: `(stage, done, total)`.
    pub(crate) type Reports = Vec<(String, usize, usize)>;

    /// Pre-trains `learner` on `train` from `rng`, saving to `saves` and continuing the save
    /// `resumed`: the finished stages (or what stopped it) and every progress report.
    pub(crate) fn pretrain(
        learner: &mut MetaLearner,
        train: &[TaskBuffer],
        rng: &mut StreamRng,
        saves: Option<&mut DirSaves>,
        resumed: Option<(PretrainState, PathBuf)>,
    ) -> (Result<Vec<PretrainStage>, PretrainError>, Reports) {
        let mut reports = Vec::new();
        let mut report =
            |stage: &str, done: usize, total: usize| reports.push((stage.to_owned(), done, total));
        let saves = saves.map(|s| s as &mut dyn PretrainSaves);
        let mut pretraining = Pretraining::new(&mut report, saves, resumed);
        let result = learner.pretrain(train, rng, &mut pretraining).map(|()| pretraining.stages().to_vec());
        drop(pretraining);
        (result, reports)
    }

    /// Keeps the last save in `<root>/save`, and asks to stop from the `stop_at`-th question on.
    pub(crate) struct DirSaves {
        root: PathBuf,
        stop_at: Option<usize>,
        asked: usize,
    }

    impl DirSaves {
        /// Saves under `root`, stopping at the `stop_at`-th question (never when `None`).
        pub(crate) fn new(root: &Path, stop_at: Option<usize>) -> Self {
            Self { root: root.to_owned(), stop_at, asked: 0 }
        }

        /// The last save and its directory.
        pub(crate) fn last(&self) -> (PretrainState, PathBuf) {
            let dir = self.root.join("save");
            (PretrainState::read(&dir).unwrap(), dir)
        }
    }

    impl PretrainSaves for DirSaves {
        fn save(
            &mut self,
            write: &mut dyn FnMut(&Path) -> Result<(), CheckpointError>,
        ) -> Result<(), CheckpointError> {
            let (tmp, dir) = (self.root.join("tmp"), self.root.join("save"));
            std::fs::create_dir_all(&tmp).unwrap();
            write(&tmp)?;
            if dir.exists() {
                std::fs::remove_dir_all(&dir).unwrap();
            }
            std::fs::rename(&tmp, &dir).unwrap();
            Ok(())
        }

        fn stop_requested(&mut self) -> bool {
            self.asked += 1;
            self.stop_at.is_some_and(|n| self.asked >= n)
        }
    }
}
