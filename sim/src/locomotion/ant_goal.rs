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
//! mujoco-py, which leaves `cfrc_ext` at zero (docs/families.md §1.3). `ant-goal-contacts` is the
//! same family with the cost computed from the engine's contact forces ([`ContactForces`]).

use std::sync::Arc;

use omrl_kernels::math;
use omrl_kernels::normal::standard_normal;
use rand::{Rng, RngCore};

use super::env::{TaskRules, sq_norm};
use super::family::{LocoFamily, LocomotionTasks, NUM_TASKS};
use super::{Backend, ContactForces, Profile};
use crate::model::inertia::{Inertial, compile_inertials};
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
/// Contact cost weight on `Σ clip(cfrc_ext, −1, 1)²`.
pub const CONTACT_COST: f64 = 0.5e-3;

/// The `ant-goal` family.
pub type AntGoal = LocoFamily<AntGoalTasks>;

/// The `ant-goal` task table: one goal per task.
#[derive(Debug, Clone)]
pub struct AntGoalTasks {
    params: PhysParams,
    goals: Vec<[f64; 2]>,
    torso: usize,
    inertials: Arc<Vec<Inertial>>,
    contacts: ContactForces,
}

impl Default for AntGoal {
    fn default() -> Self {
        Self::new(Profile::Reference)
    }
}

impl AntGoal {
    /// The family on `backend` (a [`Profile`] means rapier under it), as the reference ran it.
    pub fn new(backend: impl Into<Backend>) -> Self {
        Self::with_contact_forces(backend, ContactForces::Zero)
    }

    /// The family on `backend` with its contact cost from `contacts`
    /// ([`ContactForces::Computed`] is `ant-goal-contacts`).
    pub fn with_contact_forces(backend: impl Into<Backend>, contacts: ContactForces) -> Self {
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
            inertials: Arc::new(compile_inertials(&model)),
            contacts,
        };
        Self::build(model, tasks, backend.into())
    }

    /// The goal of task `task`.
    pub fn goal(&self, task: usize) -> [f64; 2] {
        self.tasks().goals[task]
    }

    /// The rules of task `task`.
    pub fn rules(&self, task: usize) -> AntGoalRules {
        self.tasks().rules_of(task)
    }
}

impl AntGoalTasks {
    fn rules_of(&self, task: usize) -> AntGoalRules {
        AntGoalRules {
            goal: self.goals[task],
            torso: self.torso,
            inertials: self.inertials.clone(),
            contacts: self.contacts,
        }
    }
}

/// The reference's reset, observation and reward for one goal.
#[derive(Debug, Clone)]
pub struct AntGoalRules {
    /// Goal position `(x, y)`.
    pub goal: [f64; 2],
    /// Body id of the torso (whose frame position the reward reads).
    pub torso: usize,
    /// Every body's inertial frame, for the subtree centres of mass `cfrc_ext` is taken about.
    pub inertials: Arc<Vec<Inertial>>,
    /// What the contact cost reads.
    pub contacts: ContactForces,
}

impl AntGoalRules {
    /// `0.5·10⁻³·Σ clip(cfrc_ext, −1, 1)²` of the current state (0 under [`ContactForces::Zero`]).
    pub fn contact_cost(&self, physics: &dyn Physics) -> f64 {
        self.contacts.cfrc_ext(physics, &self.inertials).map_or(0.0, |cfrc| {
            CONTACT_COST * cfrc.iter().flatten().map(|x| x.clamp(-1.0, 1.0)).map(|c| c * c).sum::<f64>()
        })
    }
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
        (-distance - CTRL_COST * sq_norm(action) - self.contact_cost(physics), false)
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
        match self.contacts {
            ContactForces::Zero => "ant-goal",
            ContactForces::Computed => "ant-goal-contacts",
        }
    }
    fn description(&self) -> &'static str {
        match self.contacts {
            ContactForces::Zero => "ant walks to a goal on the radius-2 circle (reward varies)",
            ContactForces::Computed => "ant-goal with its contact cost from the engine's contact forces",
        }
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
    /// agent and env actions coincide), plus the contact cost where it is computed.
    fn behaviour_metric(&self) -> BehaviourMetric {
        let name = match self.contacts {
            ContactForces::Zero => "L1 distance to goal",
            ContactForces::Computed => "L1 distance to goal plus the contact cost",
        };
        BehaviourMetric { name, per_step: |r, a| -r - CTRL_COST * action_sq_norm(a) }
    }
    fn task_params(&self, task: usize) -> TaskParams {
        TaskParams::from([("goal".to_owned(), self.goals[task].to_vec())])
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
                "contact cost 0: `cfrc_ext` is zero, as the reference's MuJoCo 2.0 through mujoco-py left it (docs/families.md §1.3)",
            ],
            ContactForces::Computed => &[
                "contact cost from the engine's contact forces, which the reference's runs did not have (docs/families.md §1.3)",
            ],
        }
    }
}

#[cfg(test)]
mod tests;
