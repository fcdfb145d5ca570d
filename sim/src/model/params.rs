//! The physical parameters a task may change, in MuJoCo's array layout (docs/families.md §1.7).
//!
//! These are exactly the model arrays `rand_param_envs` multiplies: `body_mass` (nbody),
//! `body_inertia` (nbody × 3 principal moments), `dof_damping` (nv) and `geom_friction` (ngeom × 3,
//! sliding / torsional / rolling). Every backend builds its world from a [`ModelDesc`] plus one of
//! these, so a task is a `PhysParams` value.

use super::desc::{ModelDesc, Vec3};
use super::inertia::{Inertial, compile_inertials};

/// Per-task physical parameters, indexed by MuJoCo body / DOF / geom id.
#[derive(Debug, Clone, PartialEq)]
pub struct PhysParams {
    /// Body masses (kg), id 0 = world.
    pub body_mass: Vec<f64>,
    /// Principal inertia moments per body, along the description's inertial axes.
    pub body_inertia: Vec<Vec3>,
    /// Viscous damping per DOF.
    pub dof_damping: Vec<f64>,
    /// `(sliding, torsional, rolling)` friction per geom, id 0 = floor. Only the sliding
    /// coefficient has a rapier analogue (docs/physics.md §2.2); the others are carried for the
    /// MuJoCo backend and for recording.
    pub geom_friction: Vec<Vec3>,
}

impl PhysParams {
    /// The description's own values (geom-derived inertia, `settotalmass` applied).
    pub fn nominal(model: &ModelDesc) -> Self {
        let inertials = compile_inertials(model);
        Self {
            body_mass: inertials.iter().map(|i| i.mass).collect(),
            body_inertia: inertials.iter().map(|i| i.inertia).collect(),
            dof_damping: model
                .joints()
                .flat_map(|(_, j)| std::iter::repeat_n(j.damping, j.kind.nv()))
                .collect(),
            geom_friction: std::iter::once(model.floor.contact.friction)
                .chain(model.geoms().map(|(_, g)| g.contact.friction))
                .collect(),
        }
    }

    /// The inertial frame of body `b` under these parameters: the description's COM and axes with
    /// this mass and these moments.
    pub fn inertial(&self, nominal: &Inertial, b: usize) -> Inertial {
        Inertial { mass: self.body_mass[b], inertia: self.body_inertia[b], ..*nominal }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::robots;

    #[test]
    fn nominal_arrays_have_mujoco_shapes() {
        let m = robots::walker2d();
        let p = PhysParams::nominal(&m);
        assert_eq!((p.body_mass.len(), p.body_inertia.len()), (8, 8));
        assert_eq!((p.dof_damping.len(), p.geom_friction.len()), (9, 8));
        assert_eq!(p.dof_damping[..4], [0.0, 0.0, 0.0, 0.1]);
        assert_eq!(p.geom_friction[0], [0.7, 0.1, 0.1]);
        assert_eq!(p.geom_friction[7], [1.9, 0.1, 0.1]);
        assert_eq!(p.body_mass[0], 0.0);
    }
}
