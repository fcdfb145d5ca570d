//! # omrl-sim — task families and environments for offline meta-RL
//!
//! The environment side of omrl, with no knowledge of learning:
//!
//! - [`Env`]: one task instance with explicit state, `reset(rng)` and `step(action)` in the
//!   spirit of Gymnasium and Brax. Actions are in agent space `[-1, 1]^A`; the env applies its
//!   family's scaling and clipping ([`ActionBox`], docs/families.md §1.0).
//! - [`TaskFamily`]: a family of 40 tasks (name, dims, horizon, per-task parameters and the
//!   reference train/test split, [`TaskSplit`]).
//! - [`FamilyReference`]: what the reference sets per family around the env (collection
//!   schedule group, meta-test budget, IDAQ's values, the meta-training config as TOML
//!   overrides), stated by each family next to its env so no other code decides by its name.
//! - [`families`] / [`family_by_name`]: the registry of every family this crate provides.
//! - [`seeding`]: derivation of independent RNG streams from one run seed.
//! - [`Trajectory`]: the record of one episode, as stored in offline datasets.

pub mod env;
pub mod family;
pub mod locomotion;
pub mod model;
pub mod mt19937;
pub mod point_robot;
pub mod reference;
pub mod registry;
pub mod seeding;
pub mod trajectory;

pub use env::{ActionBox, Env, Step};
pub use family::{BehaviourMetric, TaskFamily, TaskParams, TaskSplit, action_sq_norm};
pub use reference::{EvalBudget, FamilyGroup, FamilyReference, IdaqReference};
pub use registry::{UnknownFamily, families, family_by_name};
pub use trajectory::Trajectory;
