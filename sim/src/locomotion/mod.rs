//! MuJoCo-family locomotion tasks on rapier3d (docs/families.md §1.2–§1.7; issue 5).
//!
//! - [`cheetah_vel`]: `cheetah-vel`, target velocities `linspace(1, 3, 40)`.
//! - [`ant_goal`]: `ant-goal`, goals on the radius-2 circle at angles `kπ/20` (§1.3).
//! - [`humanoid_dir`]: `humanoid-dir`, running directions `kπ/20` (§1.4).
//! - [`rand_params`]: `hopper-rand-params` and `walker-rand-params`, one machinery for both.
//! - [`contact_forces`]: whether `cfrc_ext` is zero (the reference) or computed, and the two
//!   families that compute it (`ant-goal-contacts`, `humanoid-dir-contacts`).
//! - [`env`]: the shared [`LocoEnv`] and the [`TaskRules`] a family supplies.
//! - [`family`]: the shared [`LocoFamily`] and the [`LocomotionTasks`] a family supplies.
//! - [`speed`]: seeded rollouts to rows and env-steps/s measurement (for `omrl env …`/`bench`).

pub mod ant_goal;
pub mod cheetah_vel;
pub mod contact_forces;
pub mod env;
pub mod family;
pub mod humanoid_dir;
pub mod rand_params;
pub mod speed;

use std::sync::Arc;

pub use ant_goal::AntGoal;
pub use cheetah_vel::CheetahVel;
pub use contact_forces::{ContactForces, contact_force_families};
pub use env::{LocoEnv, TaskRules};
pub use family::{HORIZON, LocoFamily, LocomotionTasks, NUM_TASKS};
pub use humanoid_dir::HumanoidDir;
pub use rand_params::RandParams;

use crate::model::{ModelDesc, PhysParams, Physics, RapierSim, SimConfig};

/// Every locomotion family on `backend`, in listing order: the registry lists them on the
/// default backend (`crate::registry::families`), `omrl bench env` on each backend it measures.
pub fn locomotion_families(backend: Backend) -> Vec<Box<dyn crate::TaskFamily>> {
    vec![
        Box::new(CheetahVel::new(backend)),
        Box::new(AntGoal::new(backend)),
        Box::new(HumanoidDir::new(backend)),
        Box::new(RandParams::new(rand_params::Robot::Hopper, backend)),
        Box::new(RandParams::new(rand_params::Robot::Walker, backend)),
    ]
}

/// Which rapier configuration a family's envs run (docs/physics.md §2.3, Table A).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Profile {
    /// rapier dt = the reference timestep, one solver iteration per rapier step
    /// ([`SimConfig::reference`]): closest to the reference dynamics. The default.
    #[default]
    Reference,
    /// One rapier step per env step with one solver iteration ([`SimConfig::fast`]): faster
    /// than MuJoCo on every family.
    Fast,
}

impl Profile {
    /// The rapier configuration for `model`.
    pub fn config(self, model: &ModelDesc) -> SimConfig {
        match self {
            Self::Reference => SimConfig::reference(model),
            Self::Fast => SimConfig::fast(),
        }
    }

    /// Lower-case name (`reference`, `fast`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Reference => "reference",
            Self::Fast => "fast",
        }
    }
}

/// The engine a family's envs run on: rapier under a [`Profile`], or (feature `mujoco`) MuJoCo
/// itself running the same description.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// rapier3d multibodies.
    Rapier(Profile),
    /// MuJoCo via pyo3 and PyPI `mujoco` (`scripts/setup-mujoco.sh`).
    #[cfg(feature = "mujoco")]
    Mujoco,
}

impl Default for Backend {
    fn default() -> Self {
        Self::Rapier(Profile::Reference)
    }
}

impl From<Profile> for Backend {
    fn from(p: Profile) -> Self {
        Self::Rapier(p)
    }
}

impl Backend {
    /// `rapier-reference`, `rapier-fast` or `mujoco`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rapier(Profile::Reference) => "rapier-reference",
            Self::Rapier(Profile::Fast) => "rapier-fast",
            #[cfg(feature = "mujoco")]
            Self::Mujoco => "mujoco",
        }
    }
}

/// The physics of `model` with `params` on `backend`.
///
/// # Panics
/// If the rapier builder does not support the model's structure (a description bug: every robot
/// here is built by the tests), or if MuJoCo is requested but cannot be loaded (check
/// `model::mujoco_sim::mujoco_version` first).
pub fn make_physics(model: &Arc<ModelDesc>, params: &PhysParams, backend: Backend) -> Box<dyn Physics> {
    match backend {
        Backend::Rapier(profile) => Box::new(
            RapierSim::new(model.clone(), params, profile.config(model))
                .unwrap_or_else(|e| panic!("{}: {e}", model.name)),
        ),
        #[cfg(feature = "mujoco")]
        Backend::Mujoco => Box::new(
            crate::model::mujoco_sim::MujocoSim::new(model.clone(), params).unwrap_or_else(|e| panic!("{e}")),
        ),
    }
}

#[cfg(test)]
mod tests;
