//! What a family's `cfrc_ext` holds (docs/families.md §1.3, §1.4): zeros, as the reference's
//! MuJoCo 2.0 through mujoco-py left it, or the engine's contact forces, as Gymnasium's v5 envs
//! compute them. The ant's contact cost and the humanoid's impact cost and the last 84 entries of
//! its observation read it; the physics is the same either way.

use super::{AntGoal, Backend, HumanoidDir};
use crate::model::inertia::Inertial;
use crate::model::kinematics::{com_based, forward, subtree_com};
use crate::model::{Physics, Wrench};

/// The families whose contact terms read the engine's contact forces
/// ([`ContactForces::Computed`]), on `backend`: registered after every reference family.
pub fn contact_force_families(backend: Backend) -> Vec<Box<dyn crate::TaskFamily>> {
    vec![
        Box::new(AntGoal::with_contact_forces(backend, ContactForces::Computed)),
        Box::new(HumanoidDir::with_contact_forces(backend, ContactForces::Computed)),
    ]
}

/// What a family's `cfrc_ext` (MuJoCo's per-body external contact wrenches) holds, and with it
/// the ant's contact cost and the humanoid's impact cost and last 84 observation entries
/// (docs/families.md §1.3, §1.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ContactForces {
    /// Zeros, as the reference's MuJoCo 2.0 through mujoco-py left `cfrc_ext`: both costs are
    /// 0. The default, and what `ant-goal` and `humanoid-dir` run.
    #[default]
    Zero,
    /// The engine's contact forces of the env step's last physics step
    /// ([`Physics::contact_wrenches`]), as Gymnasium's v5 envs compute them after
    /// `mj_rnePostConstraint`: `ant-goal-contacts` and `humanoid-dir-contacts`.
    Computed,
}

impl ContactForces {
    /// MuJoCo's `cfrc_ext` (nbody × 6) of `physics`'s current state, about the subtree centres
    /// of mass of the bodies' `inertials`; `None` for [`ContactForces::Zero`].
    pub fn cfrc_ext(self, physics: &dyn Physics, inertials: &[Inertial]) -> Option<Vec<Wrench>> {
        match self {
            Self::Zero => None,
            Self::Computed => {
                let m = physics.model();
                let com = subtree_com(m, inertials, &forward(m, inertials, physics.qpos()));
                Some(com_based(m, &com, &physics.contact_wrenches()))
            }
        }
    }
}

#[cfg(test)]
mod tests;
