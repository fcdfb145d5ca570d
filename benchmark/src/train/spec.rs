//! `RUN/run.json`: what a training run is (family, method, seed, profile, the resolved configs,
//! the dataset it read) and where it came from. A run is a pure function of this record.

use std::path::Path;

use anyhow::Context;
use omrl_agents::backbone::MetaConfig;
use omrl_agents::methods::method_by_name;
use omrl_agents::protocol::ProtocolConfig;
use serde::{Deserialize, Serialize};

use super::data::DataSummary;
use crate::profile::TrainerProfile;

/// Version of the run directory layout.
pub const RUN_SCHEMA_VERSION: u32 = 1;

/// The run record, written once when a run starts and checked on `--resume`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// [`RUN_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Task family.
    pub family: String,
    /// Method name (`csro`).
    pub method: String,
    /// Run seed: every random stream of training and evaluation derives from it.
    pub seed: u64,
    /// Profile name or path the configs were resolved from.
    pub profile: String,
    /// Meta-training config.
    pub config: MetaConfig,
    /// Test-protocol config.
    pub protocol: ProtocolConfig,
    /// Outer-loop settings.
    pub trainer: TrainerProfile,
    /// Dataset directory as given.
    pub data_dir: String,
    /// Checksum of the dataset manifest (ties the run to the exact data).
    pub data_checksum: String,
    /// Profile that generated the dataset.
    pub data_profile: String,
    /// What was selected from the dataset.
    pub data: DataSummary,
    /// omrl version that started the run.
    pub omrl_version: String,
    /// Git revision that started the run.
    pub git_revision: String,
}

impl RunSpec {
    /// The fields that must agree for a run to be resumed: everything but provenance, the
    /// data path (the data itself is pinned by its checksum) and the config sections of other
    /// methods (`MethodSpec::sections`).
    pub fn same_run(&self, other: &RunSpec) -> bool {
        let strip = |s: &RunSpec| RunSpec {
            omrl_version: String::new(),
            git_revision: String::new(),
            data_dir: String::new(),
            config: s.method_config(),
            ..s.clone()
        };
        strip(self) == strip(other)
    }

    /// The resolved config up to what the run's method reads: exactly its sections
    /// ([`MetaConfig::keep_sections`]; older `run.json`s hold every method's), so a section of
    /// another method does not make two runs of this one differ. An unknown method, or a section
    /// that does not validate, keeps the whole config.
    pub fn method_config(&self) -> MetaConfig {
        method_by_name(&self.method)
            .ok()
            .and_then(|m| self.config.keep_sections(m.sections).ok())
            .unwrap_or_else(|| self.config.clone())
    }

    /// Reads `RUN/run.json`.
    pub fn read(run: &Path) -> anyhow::Result<Self> {
        let path = run.join(RUN_FILE);
        let text = crate::bounded::read_text(&path).with_context(|| format!("reading {}", path.display()))?;
        let spec: RunSpec =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        anyhow::ensure!(
            spec.schema_version == RUN_SCHEMA_VERSION,
            "{}: schema version {} (this omrl reads {RUN_SCHEMA_VERSION})",
            path.display(),
            spec.schema_version
        );
        let invalid = |e: &dyn std::fmt::Display| anyhow::anyhow!("{}: {e}", path.display());
        spec.config.validate().map_err(|e| invalid(&e))?;
        spec.config.validate_sections(&omrl_agents::methods::sections()).map_err(|e| invalid(&e))?;
        spec.protocol.validate().map_err(|e| invalid(&e))?;
        omrl_agents::validate::Rules::new("trainer")
            .count("eval_every", spec.trainer.eval_every, omrl_agents::validate::MAX_STEPS)
            .map_err(|e| invalid(&e))?;
        Ok(spec)
    }
}

/// The run record's file name inside a run directory.
pub const RUN_FILE: &str = "run.json";
/// Per-iteration records as the reference's CSV columns.
pub const PROGRESS_CSV: &str = "progress.csv";
/// Per-iteration records as JSON lines ([`super::IterationRecord`]).
pub const PROGRESS_JSONL: &str = "progress.jsonl";
/// The latest checkpoint directory.
pub const CHECKPOINT: &str = "checkpoint";
/// Directory of `omrl eval` results, `EVAL_DIR/<protocol>-<tasks>.json`.
pub const EVAL_DIR: &str = "eval";
/// The method's pre-training summary (stages, losses, wall time), for methods that pre-train.
pub const PRETRAIN_FILE: &str = "pretrain.json";
/// The last save of a pre-training under way (docs/robustness.md §Interruption): the method's
/// networks, the stage's optimiser and progress and the random stream's position; removed once
/// the first checkpoint holds the pre-trained networks.
pub const PRETRAIN_SAVE: &str = "pretrain-save";
