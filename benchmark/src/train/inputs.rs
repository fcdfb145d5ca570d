//! What a run reads (docs/dataset.md §2.5): its family, the data selected from its store, the
//! context layout, and the store itself; opened for a new run and re-opened for a finished one.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use omrl_agents::backbone::ContextLayout;
use omrl_sim::TaskFamily;

use super::data::{self, MetaData};
use super::spec::RunSpec;
use crate::store::Store;

/// The family, store and data of a run, as `omrl train` and `omrl eval` both need them.
pub struct RunInputs {
    /// The store's family.
    pub family: Box<dyn TaskFamily>,
    /// The selected data.
    pub data: MetaData,
    /// The context layout the config implies.
    pub layout: ContextLayout,
    /// The store the data came from (the OOD-behaviour protocol reads its policy files).
    pub store: Store,
}

/// Opens the store of `spec`-to-be and selects its data.
pub(super) fn open_inputs(
    store: &Store,
    cfg: &omrl_agents::backbone::MetaConfig,
) -> anyhow::Result<RunInputs> {
    let m = store.manifest();
    let family = omrl_sim::family_by_name(&m.family)?;
    let data = data::load(store, cfg)?;
    let layout = ContextLayout {
        obs_dim: m.obs_dim,
        action_dim: m.action_dim,
        with_next_obs: cfg.use_next_obs_in_context,
    };
    Ok(RunInputs { family, data, layout, store: store.clone() })
}

/// Re-opens the inputs of an existing run (for `omrl eval`), from `data` or the run's own
/// data directory, checking it is the same dataset.
pub fn reopen(spec: &RunSpec, data: Option<&Path>) -> anyhow::Result<RunInputs> {
    let dir = data.map_or_else(|| PathBuf::from(&spec.data_dir), Path::to_path_buf);
    let store = Store::open(&dir).with_context(|| {
        if data.is_none() && Path::new(&spec.data_dir).is_relative() {
            format!(
                "the run's dataset `{}` is a path relative to the directory `omrl train` ran in; run from \
                 there or pass --data",
                spec.data_dir
            )
        } else {
            format!("opening the run's dataset {}", dir.display())
        }
    })?;
    if !store.manifest().identifies(&spec.data_checksum, &spec.omrl_version, &spec.git_revision) {
        bail!(
            "dataset {} is not the one the run was trained on (the run's data_checksum is {}, the \
             store's {})",
            dir.display(),
            spec.data_checksum,
            store.manifest().data_checksum()
        );
    }
    open_inputs(&store, &spec.config)
}
