//! Robot descriptions and the engines that run them (docs/physics.md §2, issue 5).
//!
//! - [`desc`]: the project-native description format (MuJoCo vocabulary, plain data).
//! - [`robots`]: half-cheetah, hopper and walker2d written from the reference XMLs.
//! - [`inertia`]: geom-derived mass and inertia, as MuJoCo's compiler computes them.
//! - [`params`]: the per-task physical parameters (the arrays rand-params randomises).
//! - [`physics`]: the engine-independent [`Physics`] trait (MuJoCo-layout qpos/qvel/xpos).
//! - [`rapier_sim`]: the generic builder onto rapier3d multibodies and its backend.
//! - [`mjcf`]: the description written as MJCF; `mujoco_sim` (feature `mujoco`) runs it on
//!   MuJoCo through pyo3.

pub mod desc;
pub mod inertia;
pub mod mjcf;
#[cfg(feature = "mujoco")]
pub mod mujoco_sim;
pub mod params;
pub mod physics;
pub mod rapier_sim;
pub mod robots;

pub use desc::ModelDesc;
pub use params::PhysParams;
pub use physics::Physics;
pub use rapier_sim::{RapierSim, SimConfig};
