//! Meta-test protocols (docs/protocols.md §4).
//!
//! A trained agent is seen through [`MetaPolicy`]; a [`ContextCollector`] decides how one
//! evaluation run on one task gathers its context and when it re-infers z; [`evaluate`] runs a
//! collector on a family's tasks, [`ProtocolConfig::num_evals`] times each, in parallel and
//! deterministically, and aggregates as the reference does (§4.5).
//!
//! The reference's three protocols are [`Protocol::Online`] ([`OnlineCollector`], §4.2),
//! [`Protocol::Np`] ([`NpCollector`], §4.3) and [`Protocol::Offline`] ([`OfflineCollector`],
//! §4.4). IDAQ's return-based procedure (docs/methods.md §5.2–§5.3) is [`IdaqCollector`], built per
//! evaluation from the train tasks' buffers. UNICORN's OOD-behaviour test (docs/protocols.md §4.8) is
//! [`OodBehaviourCollector`], whose runs take their contexts from stored behaviour policies:
//!
//! ```text
//! let cfg = ProtocolConfig::reference(family.name())?;
//! let np = evaluate(&agent, family, &split.test, Protocol::Np.collector(), &|_| None, &cfg, seed)?;
//! let off = evaluate(&agent, family, &split.test, Protocol::Offline.collector(),
//!                    &|t| buffers.get(&t), &cfg, seed)?;
//! let idaq = IdaqCollector::reference(&agent, &train_buffers, family.name(), embedding_batch_size, seed)?;
//! let idaq_result = evaluate(&agent, family, &split.test, &idaq, &|_| None, &cfg, seed)?;
//! ```
//!
//! Every reported trajectory records the z it ran; [`context_shift`] measures how far a
//! protocol's final z's lie from the z's of the tasks' offline contexts (issue 4).

#[cfg(test)]
mod belief_tests;
pub mod bench;
mod collect;
mod config;
mod evaluate;
mod idaq;
mod ood;
#[cfg(test)]
mod ood_tests;
mod record;
mod shift;
#[cfg(test)]
mod testkit;
#[cfg(test)]
mod tests;

pub use crate::backbone::{BeliefFilter, MetaPolicy, Protocol};
pub use collect::{ContextCollector, NpCollector, OfflineCollector, OnlineCollector};
pub use config::{ProtocolConfig, ProtocolError};
pub use evaluate::{OfflineLookup, ProtocolResult, TaskResult, evaluate};
pub use idaq::IdaqCollector;
pub use ood::{ContextSource, OodBehaviourCollector};
pub use record::{EpisodeLog, ExplorationRecord, TrajectoryRecord, ZSource};
pub use shift::{
    ContextShift, OfflineReference, ShiftConfig, TaskLatents, TaskShift, context_shift, final_latents,
    offline_reference,
};
