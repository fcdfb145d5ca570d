//! `ant-goal` (docs/families.md §1.3): the ant walks to a per-task goal on a circle of radius 2.
//!
//! obs (29) = `qpos` (15: torso x, y, z, quaternion `(w, x, y, z)`, eight joint angles) and
//! `qvel` (14: torso linear velocity in the world frame, angular velocity in the torso frame,
//! eight joint velocities); reward `−(|p_x − g_x| + |p_y − g_y|) − 0.1·‖a‖² − contact cost` with `p`
//! the torso frame's xy after the step; dt = 0.01 × 5 = 0.05; reset `qpos0 + U(−0.1, 0.1)` on all
//! 15 coordinates (the quaternion is not renormalised) and `0.1·N(0, 1)` velocities, clamped into
//! the joint ranges like every locomotion reset (docs/physics.md §2.3); 200 steps, time limit
//! only; goals `2·(cos kπ/20, sin kπ/20)`, `k = 0 … 39`.
//!
//! The contact cost `0.5·10⁻³·Σ clip(cfrc_ext, −1, 1)²` is 0: the reference ran MuJoCo 2.0 through
//! mujoco-py, which leaves `cfrc_ext` at zero (docs/families.md §1.3). omrl does not compute
//! contact forces.

use std::sync::Arc;

use omrl_kernels::math;
use omrl_kernels::normal::standard_normal;
use rand::{Rng, RngCore};

use super::env::{TaskRules, sq_norm};
use super::family::{LocoFamily, LocomotionTasks, NUM_TASKS};
use super::{Backend, Profile};
use crate::model::{PhysParams, Physics, robots};
use crate::point_robot::linspace;
use crate::reference::{ANT_GOAL_EVAL, LOCOMOTION_IDAQ};
use crate::{BehaviourMetric, FamilyGroup, FamilyReference, TaskParams, action_sq_norm};

/// Observation dimension: `qpos` (15) and `qvel` (14).
pub const OBS_DIM: usize = 29;
/// Radius of the goal circle.
pub const GOAL_RADIUS: f64 = 2.0;
/// Control cost weight.
pub const CTRL_COST: f64 = 0.1;
/// Half-width of the uniform reset noise on `qpos`.
pub const RESET_QPOS_NOISE: f64 = 0.1;
/// Standard deviation of the Gaussian reset noise on `qvel`.
pub const RESET_QVEL_STD: f64 = 0.1;

/// The `ant-goal` family.
pub type AntGoal = LocoFamily<AntGoalTasks>;

/// The `ant-goal` task table: one goal per task.
#[derive(Debug, Clone)]
pub struct AntGoalTasks {
    params: PhysParams,
    goals: Vec<[f64; 2]>,
    torso: usize,
}

impl Default for AntGoal {
    fn default() -> Self {
        Self::new(Profile::Reference)
    }
}

impl AntGoal {
    /// The family on `backend` (a [`Profile`] means rapier under it).
    pub fn new(backend: impl Into<Backend>) -> Self {
        let model = Arc::new(robots::ant());
        // numpy's `linspace(0, 2π, 41)[:-1]`: `k · 2π/40`, as `linspace` rounds it.
        let goals = linspace(0.0, 2.0 * std::f64::consts::PI, NUM_TASKS + 1)
            .take(NUM_TASKS)
            .map(|a| [GOAL_RADIUS * math::cos(a), GOAL_RADIUS * math::sin(a)])
            .collect();
        let tasks = AntGoalTasks {
            params: PhysParams::nominal(&model),
            goals,
            torso: model.body_id("torso").expect("the ant has a torso"),
        };
        Self::build(model, tasks, backend.into())
    }

    /// The goal of task `task`.
    pub fn goal(&self, task: usize) -> [f64; 2] {
        self.tasks().goals[task]
    }
}

/// The reference's reset, observation and reward for one goal.
#[derive(Debug, Clone)]
pub struct AntGoalRules {
    /// Goal position `(x, y)`.
    pub goal: [f64; 2],
    /// Body id of the torso (whose frame position the reward reads).
    pub torso: usize,
}

impl TaskRules for AntGoalRules {
    fn obs_dim(&self) -> usize {
        OBS_DIM
    }

    fn initial_state(&self, physics: &dyn Physics, rng: &mut dyn RngCore) -> (Vec<f64>, Vec<f64>) {
        let m = physics.model();
        let qpos =
            m.qpos0().iter().map(|q| q + rng.random_range(-RESET_QPOS_NOISE..RESET_QPOS_NOISE)).collect();
        let qvel = (0..m.nv()).map(|_| RESET_QVEL_STD * standard_normal(rng)).collect();
        (qpos, qvel)
    }

    fn observe(&self, physics: &dyn Physics) -> Vec<f64> {
        let mut obs = Vec::with_capacity(OBS_DIM);
        obs.extend_from_slice(physics.qpos());
        obs.extend_from_slice(physics.qvel());
        obs
    }

    fn reward_and_termination(
        &self,
        _qpos_before: &[f64],
        physics: &dyn Physics,
        action: &[f64],
    ) -> (f64, bool) {
        let p = physics.xpos(self.torso);
        let distance = (p[0] - self.goal[0]).abs() + (p[1] - self.goal[1]).abs();
        (-distance - CTRL_COST * sq_norm(action), false)
    }
}

/// The authors' `configs/ant-goal.json` where it differs from the MuJoCo defaults
/// (docs/configs.md §5.2), and CORRO's CVAE widths for the ant.
const ANT_GOAL_OVERRIDES: &str = r#"
meta_batch = 10
embedding_batch_size = 512
num_train_steps_per_itr = 2000
checkpoints = [100000, 1000000, 50000]
csro.club_loss_weight = 50.0
corro.cvae_hidden = 128
corro.cvae_latent = 64
"#;

impl LocomotionTasks for AntGoalTasks {
    fn name(&self) -> &'static str {
        "ant-goal"
    }
    fn description(&self) -> &'static str {
        "ant walks to a goal on the radius-2 circle (reward varies)"
    }
    /// 800-step evaluation and `configs/ant-goal.json`.
    fn reference(&self) -> FamilyReference {
        FamilyReference {
            group: FamilyGroup::Locomotion,
            eval: ANT_GOAL_EVAL,
            idaq: LOCOMOTION_IDAQ,
            meta_overrides: &[ANT_GOAL_OVERRIDES],
        }
    }
    /// The L1 distance to the goal, `−r − 0.1·‖a‖²` per step (the control range is `[−1, 1]`, so
    /// agent and env actions coincide, and the contact cost is 0).
    fn behaviour_metric(&self) -> BehaviourMetric {
        BehaviourMetric { name: "L1 distance to goal", per_step: |r, a| -r - CTRL_COST * action_sq_norm(a) }
    }
    fn task_params(&self, task: usize) -> TaskParams {
        TaskParams::from([("goal".to_owned(), self.goals[task].to_vec())])
    }
    fn rules(&self, task: usize) -> Arc<dyn TaskRules> {
        Arc::new(AntGoalRules { goal: self.goals[task], torso: self.torso })
    }
    fn physics_params(&self, _task: usize) -> &PhysParams {
        &self.params
    }
    fn caveats(&self) -> &'static [&'static str] {
        &[
            "contact cost 0: `cfrc_ext` is zero, as the reference's MuJoCo 2.0 through mujoco-py left it (docs/families.md §1.3)",
        ]
    }
}

#[cfg(test)]
mod tests;
