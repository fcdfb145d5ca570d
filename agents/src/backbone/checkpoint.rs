//! Saving and restoring a [`MetaLearner`] exactly: weights with their parameter ids (burnpack,
//! so Adam's per-parameter state finds them again), the optimiser state, the target V, the
//! method's networks, α and the step counter. A learner restored from a checkpoint continues
//! with the same bits as one that never stopped (tested in `backbone::tests`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::learner::{MetaLearner, adam};
use super::persist::{CheckpointError, load_module, load_optimizer, save_module, save_optimizer};
use super::{ContextLayout, MetaConfig, MethodSpec};

/// File names inside a checkpoint directory (the method adds its own).
const BACKBONE: &str = "backbone.bpk";
const V_TARGET: &str = "v_target.bpk";
const OPTIMIZER: &str = "optimizer.bpk";
const STATE: &str = "learner.json";

/// The scalar state beside the tensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LearnerState {
    method: String,
    config: MetaConfig,
    layout: ContextLayout,
    alpha_raw: f64,
    steps: u64,
}

/// Writes `learner` into the existing directory `dir` (the caller makes the directory appear
/// atomically, e.g. by writing a temporary one and renaming it).
pub fn save_learner(learner: &MetaLearner, dir: &Path) -> Result<(), CheckpointError> {
    save_module(learner.model(), &dir.join(BACKBONE))?;
    save_module(learner.v_target(), &dir.join(V_TARGET))?;
    learner.method().save(dir)?;
    save_optimizer(learner.optimizer(), &dir.join(OPTIMIZER))?;
    let path = dir.join(STATE);
    let state = LearnerState {
        method: learner.spec().name.to_owned(),
        config: learner.config().clone(),
        layout: learner.layout(),
        alpha_raw: learner.alpha_raw(),
        steps: learner.steps(),
    };
    let json = serde_json::to_string_pretty(&state).expect("the state serialises");
    std::fs::write(&path, json).map_err(|e| CheckpointError::new(&path, e))
}

/// Restores a learner saved by [`save_learner`] from `dir`. The saved method and config must
/// equal `spec`'s and `cfg`, up to the sections the method does not read (a run resumed under
/// another config is an error, not a silent mix).
pub fn load_learner(
    dir: &Path,
    spec: &'static MethodSpec,
    cfg: &MetaConfig,
) -> Result<MetaLearner, CheckpointError> {
    let path = dir.join(STATE);
    let text = std::fs::read_to_string(&path).map_err(|e| CheckpointError::new(&path, e))?;
    let state: LearnerState = serde_json::from_str(&text).map_err(|e| CheckpointError::new(&path, e))?;
    // Older checkpoints hold every method's section; only the method's own define the run.
    let same = |a: &MetaConfig, b: &MetaConfig| match (
        a.keep_sections(spec.sections),
        b.keep_sections(spec.sections),
    ) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if state.method != spec.name || !same(&state.config, cfg) {
        return Err(CheckpointError::new(&path, "was saved by a different method or meta-training config"));
    }
    // Any weights will do: every parameter (and its id) is replaced by the files'.
    let mut rng = omrl_sim::seeding::stream(0, &["checkpoint", "placeholder"]);
    let mut learner = MetaLearner::new(spec, cfg, state.layout, &mut rng);
    let mut model = learner.model().clone();
    load_module(&mut model, &dir.join(BACKBONE))?;
    let mut v_target = learner.v_target().clone();
    load_module(&mut v_target, &dir.join(V_TARGET))?;
    learner.method_mut().load(dir)?;
    let optim = load_optimizer(adam(), &dir.join(OPTIMIZER))?;
    learner.restore(model, v_target, optim, state.alpha_raw, state.steps);
    Ok(learner)
}
