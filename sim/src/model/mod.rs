//! Robot descriptions and the engines that run them (docs/physics.md §2, issue 5).
//!
//! - [`desc`]: the project-native description format (MuJoCo vocabulary, plain data).
//! - [`robots`]: half-cheetah, hopper, walker2d, ant and humanoid written from the reference XMLs.
//! - [`inertia`]: geom-derived mass and inertia, as MuJoCo's compiler computes them.
//! - [`params`]: the per-task physical parameters (the arrays rand-params randomises).
//! - [`physics`]: the engine-independent [`Physics`] trait (MuJoCo-layout qpos/qvel/xpos).
//! - [`kinematics`]: MuJoCo's body frames, `cinert`, `cvel` and centres of mass from `qpos`/`qvel`
//!   in `f64` (the humanoid's observation and reward).
//! - `pose`: rigid transforms in `f64` for the free root and welded bodies.
//! - [`rapier_sim`]: the generic builder onto rapier3d multibodies and its backend.
//! - [`mjcf`]: the description written as MJCF; `mujoco_sim` (feature `mujoco`) runs it on
//!   MuJoCo through pyo3.

pub mod desc;
pub mod inertia;
pub mod kinematics;
pub mod mjcf;
#[cfg(feature = "mujoco")]
pub mod mujoco_sim;
pub mod params;
pub mod physics;
mod pose;
pub mod rapier_sim;
pub mod robots;

pub use desc::ModelDesc;
pub use params::PhysParams;
pub use physics::{Physics, Wrench};
pub use rapier_sim::{RapierSim, SimConfig};
