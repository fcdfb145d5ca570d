//! The files under every saved state (checkpoints, pre-training saves): a module's weights
//! with their parameter ids (burnpack, so Adam's per-parameter state finds them again) and an
//! optimiser's state in canonical bytes, with errors that name the file. A leaf of the backbone:
//! it imports none of its other modules.

use std::path::Path;

use burn::module::Module;
use burn::optim::{ModuleOptimizer, OptimizerRecord};
use burn::store::{BurnpackStore, ModuleSnapshot};

/// A failure to save or restore a learner or a pre-training, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("checkpoint file {path}: {problem}")]
pub struct CheckpointError {
    /// The file involved.
    pub path: String,
    /// What went wrong.
    pub problem: String,
}

impl CheckpointError {
    pub(crate) fn new(path: &Path, problem: impl std::fmt::Display) -> Self {
        Self { path: path.display().to_string(), problem: problem.to_string() }
    }
}

fn store(path: &Path) -> BurnpackStore {
    BurnpackStore::from_file(path).auto_extension(false).overwrite(true)
}

/// Writes every parameter of `module`, with its id, to `path`.
pub fn save_module<M: Module>(module: &M, path: &Path) -> Result<(), CheckpointError> {
    module.save_into(&mut store(path)).map_err(|e| CheckpointError::new(path, e))
}

/// Loads every parameter of `module` (values and ids) from `path`; a missing or mis-shaped
/// tensor is an error.
pub fn load_module<M: Module>(module: &mut M, path: &Path) -> Result<(), CheckpointError> {
    let result = module.load_from(&mut store(path)).map_err(|e| CheckpointError::new(path, e))?;
    if !result.missing.is_empty() || !result.errors.is_empty() {
        return Err(CheckpointError::new(
            path,
            format!("missing {:?}, errors {:?}", result.missing, result.errors),
        ));
    }
    Ok(())
}

/// Writes an optimiser's state to `path` with its tensors in name order. burn writes them in the
/// iteration order of a per-process hash map, so two identical runs would write different bytes;
/// reading the record back yields the tensors sorted by name, and writing that is canonical.
pub(crate) fn save_optimizer(optimizer: &ModuleOptimizer, path: &Path) -> Result<(), CheckpointError> {
    let canonical = optimizer
        .to_record()
        .into_bytes()
        .and_then(OptimizerRecord::from_bytes)
        .and_then(OptimizerRecord::into_bytes)
        .map_err(|e| CheckpointError::new(path, e))?;
    std::fs::write(path, &*canonical).map_err(|e| CheckpointError::new(path, e))
}

/// `fresh` (a new optimiser of the saved kind) with the state [`save_optimizer`] wrote to `path`.
pub(crate) fn load_optimizer(
    fresh: ModuleOptimizer,
    path: &Path,
) -> Result<ModuleOptimizer, CheckpointError> {
    fresh.load(path).map_err(|e| CheckpointError::new(path, e))
}
