//! Offline meta-training runs: the dataset selection (docs/dataset.md §2.5), the outer loop with per-iteration
//! evaluation and checkpoints (docs/backbone.md §3.5), and what a run directory holds (docs/protocols.md §4.6).
//!
//! A run directory `RUN/` holds `run.json` ([`RunSpec`]), `progress.csv` / `progress.jsonl`
//! (one [`IterationRecord`] per iteration), `checkpoint/` (the latest learner and trainer
//! state, replaced atomically after every iteration) and `eval/` (results of `omrl eval`).

mod checksums;
pub mod data;
mod inputs;
mod protocol;
mod record;
mod run;
mod spec;

pub use checksums::CHECKSUMS;
pub use inputs::{RunInputs, reopen};
pub use protocol::{TestProtocol, evaluate_protocol, ood_sources};
pub use record::{IterationEval, IterationRecord, ProtocolSummary, progress_csv, progress_jsonl};
pub use run::{
    Interrupted, TrainOptions, TrainReport, eval_command_seed, load_checkpoint, save_eval, train, train_until,
};
pub use spec::{
    CHECKPOINT, EVAL_DIR, PRETRAIN_FILE, PROGRESS_CSV, PROGRESS_JSONL, RUN_FILE, RUN_SCHEMA_VERSION, RunSpec,
};
