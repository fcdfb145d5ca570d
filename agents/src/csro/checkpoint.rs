//! Saving and restoring a [`CsroLearner`] exactly: weights with their parameter ids (burnpack,
//! so Adam's per-parameter state finds them again), the optimiser state, the target V, α and
//! the step counter. A learner restored from a checkpoint continues with the same bits as one
//! that never stopped (tested in `csro::tests`).

use std::path::Path;

use burn::module::Module;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use super::learner::{CsroLearner, CsroModel, adam};
use crate::backbone::{ContextLayout, MetaConfig};
use crate::nn::target_copy;

/// File names inside a checkpoint directory.
const MODEL: &str = "model.bpk";
const V_TARGET: &str = "v_target.bpk";
const OPTIMIZER: &str = "optimizer.bpk";
const STATE: &str = "learner.json";

/// A failure to save or restore a learner, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("checkpoint file {path}: {problem}")]
pub struct CheckpointError {
    /// The file involved.
    pub path: String,
    /// What went wrong.
    pub problem: String,
}

impl CheckpointError {
    fn new(path: &Path, problem: impl std::fmt::Display) -> Self {
        Self { path: path.display().to_string(), problem: problem.to_string() }
    }
}

/// The scalar state beside the tensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LearnerState {
    config: MetaConfig,
    layout: ContextLayout,
    alpha_raw: f64,
    steps: u64,
}

fn store(path: &Path) -> BurnpackStore {
    BurnpackStore::from_file(path).auto_extension(false).overwrite(true)
}

/// Writes `learner` into the existing directory `dir` (the caller makes the directory appear
/// atomically, e.g. by writing a temporary one and renaming it).
pub fn save_learner(learner: &CsroLearner, dir: &Path) -> Result<(), CheckpointError> {
    let path = dir.join(MODEL);
    learner.model().save_into(&mut store(&path)).map_err(|e| CheckpointError::new(&path, e))?;
    let path = dir.join(V_TARGET);
    learner.v_target().save_into(&mut store(&path)).map_err(|e| CheckpointError::new(&path, e))?;
    let path = dir.join(OPTIMIZER);
    learner.optimizer().save(&path).map_err(|e| CheckpointError::new(&path, e))?;
    let path = dir.join(STATE);
    let state = LearnerState {
        config: learner.config().clone(),
        layout: learner.layout(),
        alpha_raw: learner.alpha_raw(),
        steps: learner.steps(),
    };
    let json = serde_json::to_string_pretty(&state).expect("the state serialises");
    std::fs::write(&path, json).map_err(|e| CheckpointError::new(&path, e))
}

/// Restores a learner saved by [`save_learner`] from `dir`. The saved config must equal `cfg`
/// (a run resumed under another config is an error, not a silent mix).
pub fn load_learner(dir: &Path, cfg: &MetaConfig) -> Result<CsroLearner, CheckpointError> {
    let path = dir.join(STATE);
    let text = std::fs::read_to_string(&path).map_err(|e| CheckpointError::new(&path, e))?;
    let state: LearnerState = serde_json::from_str(&text).map_err(|e| CheckpointError::new(&path, e))?;
    if &state.config != cfg {
        return Err(CheckpointError::new(&path, "was saved under a different meta-training config"));
    }
    let device = Device::flex().autodiff();
    // Any weights will do: every parameter (and its id) is replaced by the file's.
    let mut rng = omrl_sim::seeding::stream(0, &["checkpoint", "placeholder"]);
    let mut model = CsroModel::new(cfg, &state.layout, &mut rng, &device);
    let path = dir.join(MODEL);
    load_all(&mut model, &path)?;
    let mut v_target = target_copy(&model.v);
    let path = dir.join(V_TARGET);
    load_all(&mut v_target, &path)?;
    let path = dir.join(OPTIMIZER);
    let optim = adam().load(&path).map_err(|e| CheckpointError::new(&path, e))?;
    Ok(CsroLearner::from_parts(cfg, state.layout, (model, v_target, optim), state.alpha_raw, state.steps))
}

/// Loads every tensor of `module` from `path`; a missing or mis-shaped tensor is an error.
fn load_all<M: Module>(module: &mut M, path: &Path) -> Result<(), CheckpointError> {
    let result = module.load_from(&mut store(path)).map_err(|e| CheckpointError::new(path, e))?;
    if !result.missing.is_empty() || !result.errors.is_empty() {
        return Err(CheckpointError::new(
            path,
            format!("missing {:?}, errors {:?}", result.missing, result.errors),
        ));
    }
    Ok(())
}
