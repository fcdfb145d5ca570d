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
//! §1.4, as for the ant's contact cost). `qfrc_actuator` is `gear · clip(ctrl)` on each motor's
//! DOF, exact for motors.

use std::sync::Arc;

use omrl_kernels::math;
use rand::{Rng, RngCore};

use super::env::{LocoEnv, TaskRules, sq_norm};
use super::{Backend, Profile, make_physics};
use crate::model::inertia::{Inertial, compile_inertials};
use crate::model::kinematics::{cinert, cvel, forward, mass_center, subtree_com};
use crate::model::{ModelDesc, PhysParams, Physics, robots};
use crate::point_robot::linspace;
use crate::reference::{LOCOMOTION_EVAL, LOCOMOTION_IDAQ};
use crate::{BehaviourMetric, Env, FamilyGroup, FamilyReference, TaskFamily, TaskParams, TaskSplit};

/// Number of tasks.
pub const NUM_TASKS: usize = 40;
/// Episode length.
pub const HORIZON: usize = 200;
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
/// Half-width of the uniform reset noise on `qpos` and `qvel`.
pub const RESET_NOISE: f64 = 0.01;
/// The motors' control range is `[−0.4, 0.4]`: agent actions are scaled by this.
const CTRL_SCALE: f64 = 0.4;
/// `VELOCITY_WEIGHT · frame_skip`: the velocity term per unit of `u·Δc/dt`.
const VELOCITY_PER_SPEED: f64 = VELOCITY_WEIGHT * 5.0;

/// The `humanoid-dir` family.
#[derive(Debug, Clone)]
pub struct HumanoidDir {
    model: Arc<ModelDesc>,
    params: PhysParams,
    inertials: Arc<Vec<Inertial>>,
    directions: Vec<f64>,
    backend: Backend,
}

impl Default for HumanoidDir {
    fn default() -> Self {
        Self::new(Profile::Reference)
    }
}

impl HumanoidDir {
    /// The family on `backend` (a [`Profile`] means rapier under it).
    pub fn new(backend: impl Into<Backend>) -> Self {
        let model = Arc::new(robots::humanoid());
        let params = PhysParams::nominal(&model);
        let inertials = Arc::new(compile_inertials(&model));
        // numpy's `linspace(0, 2π, 41)[:-1]`: `k · 2π/40`, as `linspace` rounds it.
        let directions = linspace(0.0, 2.0 * std::f64::consts::PI, NUM_TASKS + 1).take(NUM_TASKS).collect();
        Self { model, params, inertials, directions, backend: backend.into() }
    }

    /// The direction `θ` of task `task` (radians).
    pub fn direction(&self, task: usize) -> f64 {
        self.directions[task]
    }

    /// The rules of task `task`.
    pub fn rules(&self, task: usize) -> HumanoidDirRules {
        let theta = self.directions[task];
        HumanoidDirRules {
            direction: [math::cos(theta), math::sin(theta)],
            inertials: self.inertials.clone(),
            motor_dofs: self.model.motor_dofs(),
        }
    }

    /// A concrete env for task `task`.
    pub fn env(&self, task: usize) -> LocoEnv {
        LocoEnv::new(
            make_physics(&self.model, &self.params, self.backend),
            Arc::new(self.rules(task)),
            HORIZON,
        )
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
        obs.resize(OBS_DIM, 0.0); // cfrc_ext: zeros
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
        let reward = VELOCITY_WEIGHT * progress / m.timestep - CTRL_COST * sq_norm(action) + ALIVE_BONUS;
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

impl TaskFamily for HumanoidDir {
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
    /// `u·Δc/dt = (r − 5 + 0.1·‖0.4·a‖²)/1.25` per step (the impact cost is 0).
    fn behaviour_metric(&self) -> Option<BehaviourMetric> {
        Some(BehaviourMetric {
            name: "speed along the direction",
            per_step: |r, a| {
                let ctrl: f64 =
                    a.iter().map(|&x| CTRL_SCALE * f64::from(x).clamp(-1.0, 1.0)).map(|c| c * c).sum();
                (r - ALIVE_BONUS + CTRL_COST * ctrl) / VELOCITY_PER_SPEED
            },
        })
    }
    fn name(&self) -> &str {
        "humanoid-dir"
    }
    fn description(&self) -> &str {
        "humanoid runs in one of 40 directions (reward varies)"
    }
    fn obs_dim(&self) -> usize {
        OBS_DIM
    }
    fn action_dim(&self) -> usize {
        self.model.motors.len()
    }
    fn horizon(&self) -> usize {
        HORIZON
    }
    fn num_tasks(&self) -> usize {
        NUM_TASKS
    }
    fn dt(&self) -> Option<f64> {
        Some(self.model.dt())
    }
    fn task_params(&self, task: usize) -> TaskParams {
        TaskParams::from([("direction".to_owned(), vec![self.directions[task]])])
    }
    fn split(&self) -> TaskSplit {
        TaskSplit::interleaved(NUM_TASKS, 10)
    }
    fn make_env(&self, task: usize) -> Box<dyn Env> {
        Box::new(self.env(task))
    }
}

#[cfg(test)]
mod tests;
