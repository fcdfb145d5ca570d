//! `humanoid-dir` (docs/families.md §1.4): the humanoid runs in a per-task direction `θ_k = kπ/20`.
//!
//! obs (376) = `qpos[2:]` (22: torso height, quaternion `(w, x, y, z)`, 17 joint angles), `qvel`
//! (23), `cinert` (14 × 10), `cvel` (14 × 6), `qfrc_actuator` (23) and `cfrc_ext` (14 × 6), in
//! MuJoCo's conventions (`model::kinematics`); action 17 in `[-0.4, 0.4]` (agent actions scaled by
//! 0.4); dt = 0.003 × 5 = 0.015; reward `0.25·(u·Δc)/0.003 − 0.1·‖ctrl‖² − impact + 5` with `c` the
//! whole body's centre of mass in xy and `u = (cos θ, sin θ)`; terminated when the torso height
//! leaves `[1, 2]`; 200 steps; reset `qpos0 + U(−0.01, 0.01)` on all 24 coordinates (the quaternion
//! is not renormalised) and `U(−0.01, 0.01)` velocities, clamped into the joint ranges like every
//! locomotion reset (docs/physics.md §2.3: the knees, whose range ends at −2°, start there).
//!
//! `cfrc_ext` is emitted as zeros and the impact cost `min(0.5·10⁻⁶·‖cfrc_ext‖², 10)` is 0: the
//! reference ran MuJoCo 2.0 through mujoco-py, which leaves `cfrc_ext` at zero (docs/families.md
//! §1.4, as for the ant's contact cost); `humanoid-dir-contacts` computes both from the engine's
//! contact forces ([`ContactForces`]). `qfrc_actuator` is `gear · clip(ctrl)` on each motor's
//! DOF, exact for motors.

use std::sync::Arc;

use omrl_kernels::math;
use rand::{Rng, RngCore};

use super::env::{TaskRules, sq_norm};
use super::family::{LocoFamily, LocomotionTasks, NUM_TASKS};
use super::{Backend, ContactForces, Profile};
use crate::model::inertia::{Inertial, compile_inertials};
use crate::model::kinematics::{cinert, cvel, forward, mass_center, subtree_com};
use crate::model::{ModelDesc, PhysParams, Physics, robots};
use crate::point_robot::linspace;
use crate::reference::{LOCOMOTION_EVAL, LOCOMOTION_IDAQ};
use crate::{BehaviourMetric, FamilyGroup, FamilyReference, TaskParams};

/// Observation dimension: 22 + 23 + 140 + 84 + 23 + 84.
pub const OBS_DIM: usize = 376;
/// Weight of the velocity term, which divides by the physics timestep (not by dt).
pub const VELOCITY_WEIGHT: f64 = 0.25;
/// Control cost weight.
pub const CTRL_COST: f64 = 0.1;
/// Alive bonus per step.
pub const ALIVE_BONUS: f64 = 5.0;
/// The healthy torso heights `[lo, hi]`.
pub const HEALTHY_Z: [f64; 2] = [1.0, 2.0];
/// Impact cost weight on `‖cfrc_ext‖²`, and the cost's cap.
pub const IMPACT_COST: (f64, f64) = (0.5e-6, 10.0);
/// Half-width of the uniform reset noise on `qpos` and `qvel`.
pub const RESET_NOISE: f64 = 0.01;
/// The motors' control range is `[−0.4, 0.4]`: agent actions are scaled by this.
const CTRL_SCALE: f64 = 0.4;
/// `VELOCITY_WEIGHT · frame_skip`: the velocity term per unit of `u·Δc/dt`.
const VELOCITY_PER_SPEED: f64 = VELOCITY_WEIGHT * 5.0;

/// The `humanoid-dir` family.
pub type HumanoidDir = LocoFamily<HumanoidDirTasks>;

/// The `humanoid-dir` task table: one direction per task, and the model's inertial frames and
/// motor DOFs the rules read.
#[derive(Debug, Clone)]
pub struct HumanoidDirTasks {
    params: PhysParams,
    inertials: Arc<Vec<Inertial>>,
    motor_dofs: Vec<usize>,
    directions: Vec<f64>,
    contacts: ContactForces,
}

impl Default for HumanoidDir {
    fn default() -> Self {
        Self::new(Profile::Reference)
    }
}

impl HumanoidDir {
    /// The family on `backend` (a [`Profile`] means rapier under it), as the reference ran it.
    pub fn new(backend: impl Into<Backend>) -> Self {
        Self::with_contact_forces(backend, ContactForces::Zero)
    }

    /// The family on `backend` with its `cfrc_ext` and impact cost from `contacts`
    /// ([`ContactForces::Computed`] is `humanoid-dir-contacts`).
    pub fn with_contact_forces(backend: impl Into<Backend>, contacts: ContactForces) -> Self {
        let model = Arc::new(robots::humanoid());
        // numpy's `linspace(0, 2π, 41)[:-1]`: `k · 2π/40`, as `linspace` rounds it.
        let directions = linspace(0.0, 2.0 * std::f64::consts::PI, NUM_TASKS + 1).take(NUM_TASKS).collect();
        let tasks = HumanoidDirTasks {
            params: PhysParams::nominal(&model),
            inertials: Arc::new(compile_inertials(&model)),
            motor_dofs: model.motor_dofs(),
            directions,
            contacts,
        };
        Self::build(model, tasks, backend.into())
    }

    /// The direction `θ` of task `task` (radians).
    pub fn direction(&self, task: usize) -> f64 {
        self.tasks().directions[task]
    }

    /// The rules of task `task`.
    pub fn rules(&self, task: usize) -> HumanoidDirRules {
        self.tasks().rules_of(task)
    }
}

impl HumanoidDirTasks {
    fn rules_of(&self, task: usize) -> HumanoidDirRules {
        let theta = self.directions[task];
        HumanoidDirRules {
            direction: [math::cos(theta), math::sin(theta)],
            inertials: self.inertials.clone(),
            motor_dofs: self.motor_dofs.clone(),
            contacts: self.contacts,
        }
    }
}

/// The reference's reset, observation and reward for one direction.
#[derive(Debug, Clone)]
pub struct HumanoidDirRules {
    /// The unit direction `u = (cos θ, sin θ)`.
    pub direction: [f64; 2],
    /// Every body's inertial frame (MuJoCo body ids), for the centres of mass and `cinert`.
    pub inertials: Arc<Vec<Inertial>>,
    /// The DOF each motor drives, in actuator order.
    pub motor_dofs: Vec<usize>,
    /// What `cfrc_ext` and the impact cost read.
    pub contacts: ContactForces,
}

impl HumanoidDirRules {
    /// The whole body's centre of mass at `qpos` (the reference's `mass_center`).
    pub fn mass_center(&self, model: &ModelDesc, qpos: &[f64]) -> [f64; 3] {
        mass_center(&self.inertials, &forward(model, &self.inertials, qpos))
    }
}

impl TaskRules for HumanoidDirRules {
    fn obs_dim(&self) -> usize {
        OBS_DIM
    }

    fn initial_state(&self, physics: &dyn Physics, rng: &mut dyn RngCore) -> (Vec<f64>, Vec<f64>) {
        let m = physics.model();
        let qpos = m.qpos0().iter().map(|q| q + rng.random_range(-RESET_NOISE..RESET_NOISE)).collect();
        let qvel = (0..m.nv()).map(|_| rng.random_range(-RESET_NOISE..RESET_NOISE)).collect();
        (qpos, qvel)
    }

    fn observe(&self, physics: &dyn Physics) -> Vec<f64> {
        let m = physics.model();
        let (qpos, qvel) = (physics.qpos(), physics.qvel());
        let k = forward(m, &self.inertials, qpos);
        let com = subtree_com(m, &self.inertials, &k);
        let mut obs = Vec::with_capacity(OBS_DIM);
        obs.extend_from_slice(&qpos[2..]);
        obs.extend_from_slice(qvel);
        obs.extend(cinert(m, &self.inertials, &k, &com).iter().flatten());
        obs.extend(cvel(m, &k, qvel, &com).iter().flatten());
        let mut qfrc = vec![0.0; m.nv()];
        for ((motor, &dof), &c) in m.motors.iter().zip(&self.motor_dofs).zip(physics.ctrl()) {
            qfrc[dof] = motor.gear * c.clamp(motor.ctrlrange[0], motor.ctrlrange[1]);
        }
        obs.extend_from_slice(&qfrc);
        match self.contacts.cfrc_ext(physics, &self.inertials) {
            Some(cfrc) => obs.extend(cfrc.iter().flatten()),
            None => obs.resize(OBS_DIM, 0.0),
        }
        obs
    }

    fn reward_and_termination(
        &self,
        qpos_before: &[f64],
        physics: &dyn Physics,
        action: &[f64],
    ) -> (f64, bool) {
        let m = physics.model();
        let (before, after) = (self.mass_center(m, qpos_before), self.mass_center(m, physics.qpos()));
        let [ux, uy] = self.direction;
        let progress = ux * (after[0] - before[0]) + uy * (after[1] - before[1]);
        let impact = self.contacts.cfrc_ext(physics, &self.inertials).map_or(0.0, |cfrc| {
            let (weight, cap) = IMPACT_COST;
            (weight * cfrc.iter().flatten().map(|x| x * x).sum::<f64>()).min(cap)
        });
        let reward =
            VELOCITY_WEIGHT * progress / m.timestep - CTRL_COST * sq_norm(action) - impact + ALIVE_BONUS;
        let z = physics.qpos()[2];
        // Two comparisons, as the reference writes them: a NaN height does not terminate.
        #[allow(clippy::manual_range_contains)]
        let unhealthy = z < HEALTHY_Z[0] || z > HEALTHY_Z[1];
        (reward, unhealthy)
    }
}

/// The authors' `configs/humanoid-dir.json` where it differs from the MuJoCo defaults
/// (docs/configs.md §5.2): only the CLUB weight.
const HUMANOID_DIR_OVERRIDES: &str = r#"
csro.club_loss_weight = 50.0
"#;

impl LocomotionTasks for HumanoidDirTasks {
    fn name(&self) -> &'static str {
        match self.contacts {
            ContactForces::Zero => "humanoid-dir",
            ContactForces::Computed => "humanoid-dir-contacts",
        }
    }
    fn description(&self) -> &'static str {
        match self.contacts {
            ContactForces::Zero => "humanoid runs in one of 40 directions (reward varies)",
            ContactForces::Computed => {
                "humanoid-dir with cfrc_ext and its impact cost from the engine's contact forces"
            }
        }
    }
    /// 600-step evaluation and `configs/humanoid-dir.json`.
    fn reference(&self) -> FamilyReference {
        FamilyReference {
            group: FamilyGroup::Locomotion,
            eval: LOCOMOTION_EVAL,
            idaq: LOCOMOTION_IDAQ,
            meta_overrides: &[HUMANOID_DIR_OVERRIDES],
        }
    }
    /// The speed of the centre of mass along the task's direction,
    /// `u·Δc/dt = (r − 5 + 0.1·‖0.4·a‖²)/1.25` per step, less the impact cost over 1.25 where it is
    /// computed.
    fn behaviour_metric(&self) -> BehaviourMetric {
        BehaviourMetric {
            name: match self.contacts {
                ContactForces::Zero => "speed along the direction",
                ContactForces::Computed => "speed along the direction less the impact cost / 1.25",
            },
            per_step: |r, a| {
                let ctrl: f64 =
                    a.iter().map(|&x| CTRL_SCALE * f64::from(x).clamp(-1.0, 1.0)).map(|c| c * c).sum();
                (r - ALIVE_BONUS + CTRL_COST * ctrl) / VELOCITY_PER_SPEED
            },
        }
    }
    fn task_params(&self, task: usize) -> TaskParams {
        TaskParams::from([("direction".to_owned(), vec![self.directions[task]])])
    }
    fn rules(&self, task: usize) -> Arc<dyn TaskRules> {
        Arc::new(self.rules_of(task))
    }
    fn physics_params(&self, _task: usize) -> &PhysParams {
        &self.params
    }
    fn caveats(&self) -> &'static [&'static str] {
        match self.contacts {
            ContactForces::Zero => &[
                "impact cost 0 and the observation's `cfrc_ext` (its last 84 entries) zeros, as the reference's MuJoCo 2.0 through mujoco-py left them (docs/families.md §1.4)",
            ],
            ContactForces::Computed => &[
                "impact cost and the observation's `cfrc_ext` from the engine's contact forces, which the reference's runs did not have (docs/families.md §1.4)",
            ],
        }
    }
}

#[cfg(test)]
mod tests;
