//! The common offline meta-RL backbone every method trains on (reference-csro.md §3): per-task
//! offline buffers and meta-batch sampling (§3.1), the hyper-parameters (§3.4, §5), and BRAC's
//! pieces (§3.3 steps 4, 5, 14, 15).

pub mod brac;
mod buffer;
mod config;

pub use buffer::{ContextLayout, SacBatch, TaskBuffer, sample_context, sample_sac};
pub use config::{BracConfig, ClubVariance, CsroObjective, DmlAveraging, MetaConfig};
