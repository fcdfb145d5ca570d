//! # omrl-bench — the `omrl` command-line tool and what it drives
//!
//! - [`store`]: the offline dataset store (manifest + per-task safetensors, checksums, atomic
//!   writes, verification, NumPy export).
//! - [`profile`]: experiment profiles (`paper`, `faithful`, `fast`, `ci`) as TOML.
//! - [`collect`]: `omrl collect` — behaviour-policy training and data dumping for every task.
//! - [`train`]: `omrl train` / `omrl eval` — offline meta-training runs, checkpoints, evaluation.
//! - [`report`]: `omrl report` — results beside the paper's, curves and provenance of runs.
//! - [`analysis`]: `omrl shift` — the measured context shift and the t-SNE figure of test-task
//!   representations.
//! - [`atomic`], [`provenance`], [`progress`]: atomic file writes; version and git revision of
//!   results; progress lines where the bars cannot show.
//! - [`bounded`], [`lock`], [`interrupt`]: reads that check a file's type and size first, the
//!   one-writer lock of a store or run directory, and the clean stop on SIGTERM / Ctrl-C
//!   (docs/robustness.md).

pub mod analysis;
pub mod atomic;
pub mod bounded;
pub mod cli;
pub mod collect;
pub mod interrupt;
pub mod lock;
pub mod profile;
pub mod progress;
pub mod provenance;
pub mod report;
pub mod reproduce;
pub mod store;
pub mod sweep;
pub mod train;
