//! The common offline meta-RL backbone every method trains on (docs/backbone.md §3): per-task
//! offline buffers and meta-batch sampling (§3.1), the hyper-parameters (§3.4, docs/configs.md §5), BRAC's
//! pieces (docs/backbone.md §3.3 steps 4, 5, 14, 15), and [`MetaLearner`]: one training step in §3.3 order with a
//! [`Method`] plugged in, with exact checkpoints. It also owns the interfaces the layers above
//! implement: the method interface ([`Method`], [`MethodSpec`]) and the test-time policy
//! ([`MetaPolicy`]), so methods and protocols depend on the backbone and never the reverse.

pub mod bench;
pub mod brac;
mod buffer;
mod checkpoint;
mod config;
mod learner;
pub mod losses;
mod method;
mod persist;
mod policy;
pub(crate) mod pretrain;
mod sections;
mod stats;

pub use buffer::{ContextLayout, Episode, SacBatch, TaskBuffer, sample_context, sample_sac};
pub use checkpoint::{load_learner, save_learner};
pub use config::{BracConfig, CriticReward, MetaConfig, Sections, merge_toml};
pub(crate) use learner::adam;
pub use learner::{BackboneModel, Critics, EvalPolicy, MetaLearner};
pub use method::{
    Encoded, EncoderLoss, LoggedLoss, Method, MethodSpec, Protocol, Representation, TaskEncoder,
    TaskInference, TransitionBeliefs,
};
pub use persist::{CheckpointError, load_module, save_module};
pub use policy::{BeliefFilter, MetaPolicy};
pub use pretrain::{
    PretrainError, PretrainProgress, PretrainSaves, PretrainStage, PretrainState, Pretraining, StageCursor,
};
pub use sections::{MethodConfig, SectionSpec};
pub use stats::{Logged, StepStats, Summary};

#[cfg(test)]
mod tests;
