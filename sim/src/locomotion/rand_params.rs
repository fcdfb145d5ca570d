//! `hopper-rand-params` and `walker-rand-params` (docs/families.md §1.5–§1.7): the dynamics vary.
//!
//! One machinery for both robots. Each of the 40 tasks multiplies the model arrays element-wise by
//! log-uniform factors drawn from numpy's legacy MT19937 after `np.random.seed(1234)`, in this
//! order per task: `body_mass` (nbody) `1.5^U(−3,3)`, `body_inertia` (nbody × 3) `1.5^U(−3,3)`,
//! `dof_damping` (nv) `1.3^U(−3,3)`, `geom_friction` (ngeom × 3) `1.5^U(−3,3)`. Every element is
//! drawn, including the world body, the floor and the root DOFs. The torsional and rolling
//! friction columns have no rapier analogue: they are drawn (so the stream stays aligned),
//! recorded in the task parameters and passed to the MuJoCo backend, and unused by rapier.
//!
//! obs = `qpos[1:]` ++ `clip(qvel, −10, 10)` (hopper 11, walker 17); reward
//! `Δx/dt + 1 − 1e-3·‖a‖²`, dt = 0.004 × 4 = 0.016; reset `qpos0, 0` plus `U(±0.005)`; 200 steps.
//! Termination: hopper unless the state is finite, `|state[2:]| < 100`, height > 0.7 and
//! |angle| < 0.2; walker unless 0.8 < height < 2 and −1 < angle < 1.
//!
//! The numpy check values in the tests and in `fixtures/rand_params_numpy.json` were produced by:
//!
//! ```text
//! python3 -m venv /tmp/v && /tmp/v/bin/pip install numpy   # numpy 2.4.6
//! /tmp/v/bin/python - <<'EOF'
//! import json, numpy as np
//! def tasks(nbody, nv, ngeom, n=40):
//!     np.random.seed(1234); out = []
//!     for _ in range(n):
//!         u = lambda b, shape: (np.array(b) ** np.random.uniform(-3.0, 3.0, size=shape)).ravel().tolist()
//!         out.append({'body_mass': u(1.5, (nbody, 1)), 'body_inertia': u(1.5, (nbody, 3)),
//!                     'dof_damping': u(1.3, (nv, 1)), 'geom_friction': u(1.5, (ngeom, 3))})
//!     return out
//! res = {}
//! for name, dims in [("hopper", (5, 6, 5)), ("walker", (8, 9, 8))]:
//!     ts = tasks(*dims)
//!     res[name] = {"tasks": {str(k): ts[k] for k in [0, 1, 2, 38, 39]},
//!                  "sum_of_all_multipliers": float(sum(sum(v) for t in ts for v in t.values()))}
//! print(json.dumps(res, indent=1))
//! EOF
//! ```

use std::sync::Arc;

use omrl_kernels::math;
use rand::{Rng, RngCore};

use super::env::{TaskRules, sq_norm};
use super::family::{LocoFamily, LocomotionTasks, NUM_TASKS};
use super::{Backend, Profile};
use crate::model::{ModelDesc, PhysParams, Physics, robots};
use crate::mt19937::Mt19937;
use crate::reference::{LOCOMOTION_EVAL, LOCOMOTION_IDAQ};
use crate::{BehaviourMetric, FamilyGroup, FamilyReference, TaskParams, action_sq_norm};

/// The seed of the reference's `np.random.seed` before sampling tasks.
pub const TASK_SEED: u32 = 1234;
/// `log_scale_limit`: exponents are `U(−3, 3)`.
pub const LOG_SCALE_LIMIT: f64 = 3.0;
/// qvel is clipped to ±this in observations.
pub const QVEL_CLIP: f64 = 10.0;

/// Which robot a rand-params family uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Robot {
    /// rand_param_envs' hopper (obs 11, act 3).
    Hopper,
    /// rand_param_envs' walker2d (obs 17, act 6).
    Walker,
}

impl Robot {
    /// The robot's description.
    pub fn model(self) -> ModelDesc {
        match self {
            Self::Hopper => robots::hopper(),
            Self::Walker => robots::walker2d(),
        }
    }

    /// The family's registry name.
    pub fn family_name(self) -> &'static str {
        match self {
            Self::Hopper => "hopper-rand-params",
            Self::Walker => "walker-rand-params",
        }
    }

    /// Whether the reference keeps the episode going in this state (docs/families.md §1.5, §1.6).
    pub fn healthy(self, qpos: &[f64], qvel: &[f64]) -> bool {
        let (height, angle) = (qpos[1], qpos[2]);
        match self {
            Self::Hopper => {
                let state = qpos.iter().chain(qvel);
                state.clone().all(|x| x.is_finite())
                    && state.skip(2).all(|x| x.abs() < 100.0)
                    && height > 0.7
                    && angle.abs() < 0.2
            }
            Self::Walker => height > 0.8 && height < 2.0 && angle > -1.0 && angle < 1.0,
        }
    }
}

/// Draws `n` tasks' multipliers for `model` exactly as the reference does (module doc), each in
/// [`PhysParams`] layout (entry = factor on the nominal value).
pub fn sample_multipliers(model: &ModelDesc, n: usize, seed: u32) -> Vec<PhysParams> {
    let mut g = Mt19937::new(seed);
    let mut draw = |base: f64| math::powf(base, g.uniform(-LOG_SCALE_LIMIT, LOG_SCALE_LIMIT));
    (0..n)
        .map(|_| PhysParams {
            body_mass: (0..model.nbody()).map(|_| draw(1.5)).collect(),
            body_inertia: (0..model.nbody()).map(|_| [draw(1.5), draw(1.5), draw(1.5)]).collect(),
            dof_damping: (0..model.nv()).map(|_| draw(1.3)).collect(),
            geom_friction: (0..model.ngeom()).map(|_| [draw(1.5), draw(1.5), draw(1.5)]).collect(),
        })
        .collect()
}

/// `nominal · multipliers`, element-wise.
pub fn apply_multipliers(nominal: &PhysParams, m: &PhysParams) -> PhysParams {
    let mul3 = |a: &[f64; 3], b: &[f64; 3]| [a[0] * b[0], a[1] * b[1], a[2] * b[2]];
    PhysParams {
        body_mass: nominal.body_mass.iter().zip(&m.body_mass).map(|(a, b)| a * b).collect(),
        body_inertia: nominal.body_inertia.iter().zip(&m.body_inertia).map(|(a, b)| mul3(a, b)).collect(),
        dof_damping: nominal.dof_damping.iter().zip(&m.dof_damping).map(|(a, b)| a * b).collect(),
        geom_friction: nominal.geom_friction.iter().zip(&m.geom_friction).map(|(a, b)| mul3(a, b)).collect(),
    }
}

/// A rand-params family: one robot, 40 parameter sets.
pub type RandParams = LocoFamily<RandParamsTasks>;

/// The rand-params task table: the robot and its 40 parameter sets.
#[derive(Debug, Clone)]
pub struct RandParamsTasks {
    robot: Robot,
    tasks: Vec<PhysParams>,
    dt: f64,
}

impl RandParams {
    /// The family of `robot` on `backend` (a [`Profile`] means rapier under it), with the
    /// reference's 40 tasks.
    pub fn new(robot: Robot, backend: impl Into<Backend>) -> Self {
        let model = robot.model();
        let nominal = PhysParams::nominal(&model);
        let tasks = sample_multipliers(&model, NUM_TASKS, TASK_SEED)
            .iter()
            .map(|m| apply_multipliers(&nominal, m))
            .collect();
        let dt = model.dt();
        Self::build(Arc::new(model), RandParamsTasks { robot, tasks, dt }, backend.into())
    }

    /// `hopper-rand-params` on the reference profile.
    pub fn hopper() -> Self {
        Self::new(Robot::Hopper, Profile::Reference)
    }

    /// `walker-rand-params` on the reference profile.
    pub fn walker() -> Self {
        Self::new(Robot::Walker, Profile::Reference)
    }

    /// The physical parameters of task `task`.
    pub fn params(&self, task: usize) -> &PhysParams {
        &self.tasks().tasks[task]
    }
}

/// The shared reset, observation, reward and termination of the rand-params robots.
#[derive(Debug, Clone)]
pub struct RandParamsRules {
    /// Which robot's termination rule applies.
    pub robot: Robot,
    /// Env dt.
    pub dt: f64,
}

impl TaskRules for RandParamsRules {
    fn obs_dim(&self) -> usize {
        match self.robot {
            Robot::Hopper => 11,
            Robot::Walker => 17,
        }
    }

    fn initial_state(&self, physics: &dyn Physics, rng: &mut dyn RngCore) -> (Vec<f64>, Vec<f64>) {
        let m = physics.model();
        let qpos = m.qpos0().iter().map(|q| q + rng.random_range(-0.005..0.005)).collect();
        let qvel = (0..m.nv()).map(|_| rng.random_range(-0.005..0.005)).collect();
        (qpos, qvel)
    }

    fn observe(&self, physics: &dyn Physics) -> Vec<f64> {
        let qvel = physics.qvel().iter().map(|v| v.clamp(-QVEL_CLIP, QVEL_CLIP));
        physics.qpos()[1..].iter().copied().chain(qvel).collect()
    }

    fn reward_and_termination(
        &self,
        qpos_before: &[f64],
        physics: &dyn Physics,
        action: &[f64],
    ) -> (f64, bool) {
        let (qpos, qvel) = (physics.qpos(), physics.qvel());
        let reward = (qpos[0] - qpos_before[0]) / self.dt + 1.0 - 1e-3 * sq_norm(action);
        (reward, !self.robot.healthy(qpos, qvel))
    }
}

fn flatten(rows: &[[f64; 3]]) -> Vec<f64> {
    rows.iter().flatten().copied().collect()
}

/// `configs/hopper-rand-params.json`: s' in the context, BRAC's α from 50 up to 10⁴, CORRO's
/// larger CVAE and BOReL decoding s' (the dynamics vary); UNICORN's β and decoder width from its
/// authors' hopper config (walker's β is its own, docs/methods.md §10.2).
const RAND_PARAMS_OVERRIDES: &str = r#"
use_next_obs_in_context = true
brac.alpha_init = 50.0
brac.alpha_max = 10000.0
csro.club_loss_weight = 25.0
corro.cvae_hidden = 128
corro.cvae_latent = 64
borel.decode_state = true
unicorn.beta = 1.5
unicorn.decoder_hidden = 128
"#;

impl LocomotionTasks for RandParamsTasks {
    fn name(&self) -> &'static str {
        self.robot.family_name()
    }
    fn description(&self) -> &'static str {
        match self.robot {
            Robot::Hopper => "hopper with log-uniform body mass/inertia, damping, friction (dynamics vary)",
            Robot::Walker => "walker2d with log-uniform body mass/inertia, damping, friction (dynamics vary)",
        }
    }
    /// 600-step evaluation; hopper's config, which walker's repeats with a 40-wide z.
    fn reference(&self) -> FamilyReference {
        let meta_overrides: &'static [&'static str] = match self.robot {
            Robot::Hopper => &[RAND_PARAMS_OVERRIDES],
            Robot::Walker => &[RAND_PARAMS_OVERRIDES, "latent_size = 40\nunicorn.beta = 0.7"],
        };
        FamilyReference {
            group: FamilyGroup::Locomotion,
            eval: LOCOMOTION_EVAL,
            idaq: LOCOMOTION_IDAQ,
            meta_overrides,
        }
    }
    /// Forward velocity `Δx/dt = r − 1 + 1e-3·‖a‖²` per step (control range `[−1, 1]`).
    fn behaviour_metric(&self) -> BehaviourMetric {
        BehaviourMetric { name: "forward velocity", per_step: |r, a| r - 1.0 + 1e-3 * action_sq_norm(a) }
    }
    /// `body_mass` (nbody), `body_inertia` (nbody × 3, row-major), `dof_damping` (nv) and
    /// `geom_friction` (ngeom × 3; columns 2–3, torsional and rolling, unused by rapier).
    fn task_params(&self, task: usize) -> TaskParams {
        let p = &self.tasks[task];
        TaskParams::from([
            ("body_mass".to_owned(), p.body_mass.clone()),
            ("body_inertia".to_owned(), flatten(&p.body_inertia)),
            ("dof_damping".to_owned(), p.dof_damping.clone()),
            ("geom_friction".to_owned(), flatten(&p.geom_friction)),
        ])
    }
    fn rules(&self, _task: usize) -> Arc<dyn TaskRules> {
        Arc::new(RandParamsRules { robot: self.robot, dt: self.dt })
    }
    fn physics_params(&self, task: usize) -> &PhysParams {
        &self.tasks[task]
    }
}

#[cfg(test)]
mod tests;
