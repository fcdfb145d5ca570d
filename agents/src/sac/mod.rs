//! The SAC behaviour learner and its data schedule (docs/dataset.md §2.2, §2.3).
//!
//! - [`SacConfig`] / [`SacAgent`]: pytorch_sac's agent (twin 1024×2 critics with targets, a
//!   tanh-Gaussian actor, learned temperature), one update per call.
//! - [`ReplayBuffer`]: uniform replay with time-limit bootstrapping.
//! - [`train_behaviour`] with [`BehaviourConfig`] = [`SacConfig`] + [`ScheduleConfig`]: one SAC
//!   run on one task and its checkpoint trajectories, the offline datasets' source.
//! - [`BehaviourActor`]: a checkpoint's stored actor, acting again (the OOD-behaviour contexts).
//! - [`bench_update`]: update timing for benchmarks; [`trace_updates`]: the same updates with their
//!   inputs and outputs, for checking another implementation's numbers.

mod actor;
mod agent;
mod bench;
mod buffer;
mod config;
mod schedule;

pub use actor::BehaviourActor;
pub use agent::{DoubleQ, SacAgent, UpdateStats};
pub use bench::{
    SacStepTrace, SacUpdateTrace, SacWeights, UpdateBench, bench_update, trace_updates, update_flops,
};
pub use buffer::{Batch, ReplayBuffer};
pub use config::SacConfig;
pub use schedule::{
    BehaviourConfig, BehaviourProgress, BehaviourRun, Checkpoint, CheckpointTrigger, ScheduleConfig,
    train_behaviour,
};

#[cfg(test)]
mod tests;
