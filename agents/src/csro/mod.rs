//! CSRO (Context Shift Reduction for OMRL, NeurIPS 2023) on the common backbone
//! (reference-csro.md §3).

pub mod bench;
mod checkpoint;
mod learner;
pub mod losses;

pub use checkpoint::{CheckpointError, load_learner, save_learner};
pub use learner::{Critics, CsroLearner, CsroModel, CsroPolicy, StepStats, Summary};

#[cfg(test)]
mod tests;
