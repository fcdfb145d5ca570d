//! `cheetah-vel` (docs/families.md §1.2): the half-cheetah tracks a per-task target velocity.
//!
//! obs (20) = `qpos[1:]` (8), `qvel` (9), torso frame position `xpos` (3);
//! reward `−|v − v*| − 0.05·‖a‖²` with `v = Δqpos[0] / dt`, dt = 0.01 × 5 = 0.05;
//! reset `qpos0 + U(−0.1, 0.1)`, `0.1·N(0, 1)` velocities; 200 steps, time limit only;
//! `v*_k = linspace(1, 3, 40)[k]`.

use std::sync::Arc;

use omrl_kernels::normal::standard_normal;
use rand::{Rng, RngCore};

use super::env::{TaskRules, sq_norm};
use super::family::{LocoFamily, LocomotionTasks, NUM_TASKS};
use super::{Backend, Profile};
use crate::model::{PhysParams, Physics, robots};
use crate::point_robot::linspace;
use crate::reference::{LOCOMOTION_EVAL, LOCOMOTION_IDAQ};
use crate::{BehaviourMetric, FamilyGroup, FamilyReference, TaskParams, action_sq_norm};

/// Observation dimension.
pub const OBS_DIM: usize = 20;
/// Control cost weight (written `0.5 · 1e-1` in the reference).
pub const CTRL_COST: f64 = 0.05;

/// The `cheetah-vel` family.
pub type CheetahVel = LocoFamily<CheetahVelTasks>;

/// The `cheetah-vel` task table: one target velocity per task.
#[derive(Debug, Clone)]
pub struct CheetahVelTasks {
    params: PhysParams,
    targets: Vec<f64>,
    dt: f64,
}

impl Default for CheetahVel {
    fn default() -> Self {
        Self::new(Profile::Reference)
    }
}

impl CheetahVel {
    /// The family on `backend` (a [`Profile`] means rapier under it).
    pub fn new(backend: impl Into<Backend>) -> Self {
        let model = Arc::new(robots::half_cheetah());
        let tasks = CheetahVelTasks {
            params: PhysParams::nominal(&model),
            targets: linspace(1.0, 3.0, NUM_TASKS).collect(),
            dt: model.dt(),
        };
        Self::build(model, tasks, backend.into())
    }

    /// Target velocity of task `task`.
    pub fn target_velocity(&self, task: usize) -> f64 {
        self.tasks().targets[task]
    }
}

/// The reference's reset, observation and reward for one target velocity.
#[derive(Debug, Clone)]
pub struct CheetahRules {
    /// Target forward velocity v*.
    pub target: f64,
    /// Env dt.
    pub dt: f64,
}

impl TaskRules for CheetahRules {
    fn obs_dim(&self) -> usize {
        OBS_DIM
    }

    fn initial_state(&self, physics: &dyn Physics, rng: &mut dyn RngCore) -> (Vec<f64>, Vec<f64>) {
        let m = physics.model();
        let qpos = m.qpos0().iter().map(|q| q + rng.random_range(-0.1..0.1)).collect();
        let qvel = (0..m.nv()).map(|_| 0.1 * standard_normal(rng)).collect();
        (qpos, qvel)
    }

    fn observe(&self, physics: &dyn Physics) -> Vec<f64> {
        let torso = physics.model().body_id("torso").expect("cheetah has a torso");
        let mut obs = Vec::with_capacity(OBS_DIM);
        obs.extend_from_slice(&physics.qpos()[1..]);
        obs.extend_from_slice(physics.qvel());
        obs.extend_from_slice(&physics.xpos(torso));
        obs
    }

    fn reward_and_termination(
        &self,
        qpos_before: &[f64],
        physics: &dyn Physics,
        action: &[f64],
    ) -> (f64, bool) {
        let v = (physics.qpos()[0] - qpos_before[0]) / self.dt;
        (-(v - self.target).abs() - CTRL_COST * sq_norm(action), false)
    }
}

impl LocomotionTasks for CheetahVelTasks {
    fn name(&self) -> &'static str {
        "cheetah-vel"
    }
    fn description(&self) -> &'static str {
        "half-cheetah target forward velocity in [1, 3] m/s (reward varies)"
    }
    /// 600-step evaluation and `configs/cheetah-vel.json`.
    fn reference(&self) -> FamilyReference {
        FamilyReference {
            group: FamilyGroup::Locomotion,
            eval: LOCOMOTION_EVAL,
            idaq: LOCOMOTION_IDAQ,
            meta_overrides: &[r#"
embedding_batch_size = 100
checkpoints = [100000, 1000000, 50000]
brac.alpha_init = 50.0
"#],
        }
    }
    /// `|v − v*| = −r − 0.05·‖a‖²` per step (the control range is `[−1, 1]`, so agent and env
    /// actions coincide).
    fn behaviour_metric(&self) -> BehaviourMetric {
        BehaviourMetric { name: "abs(v − v*)", per_step: |r, a| -r - CTRL_COST * action_sq_norm(a) }
    }
    fn task_params(&self, task: usize) -> TaskParams {
        TaskParams::from([("target_velocity".to_owned(), vec![self.targets[task]])])
    }
    fn rules(&self, task: usize) -> Arc<dyn TaskRules> {
        Arc::new(CheetahRules { target: self.targets[task], dt: self.dt })
    }
    fn physics_params(&self, _task: usize) -> &PhysParams {
        &self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeding::stream;
    use crate::{Env, TaskFamily};

    #[test]
    fn dims_and_task_table() {
        let f = CheetahVel::default();
        assert_eq!((f.obs_dim(), f.action_dim(), f.horizon(), f.num_tasks()), (20, 6, 200, 40));
        assert_eq!(f.target_velocity(0), 1.0);
        assert_eq!(f.target_velocity(39), 3.0);
        // docs/families.md §1.2: the eval velocities.
        let eval: Vec<f64> = f.split().test.iter().map(|&k| f.target_velocity(k)).collect();
        let expect = [1.1026, 1.3077, 1.5128, 1.7179, 1.9231, 2.1282, 2.3333, 2.5385, 2.7436, 2.9487];
        for (v, e) in eval.iter().zip(expect) {
            assert!((v - e).abs() < 5e-5, "{v} vs {e}");
        }
        assert_eq!(f.task_params(4)["target_velocity"], vec![1.0 + 8.0 / 39.0]);
    }

    #[test]
    fn observation_layout_and_reward_on_constructed_states() {
        let f = CheetahVel::default();
        let mut env = f.env(0);
        let qpos = [0.3, -0.05, 0.1, 0.2, -0.3, 0.1, -0.2, 0.4, 0.05];
        let qvel = [1.0, 0.1, -0.2, 0.3, 0.0, 0.0, 0.5, -0.5, 0.2];
        let obs = env.set_state(&qpos, &qvel);
        assert_eq!(obs.len(), 20);
        for (o, q) in obs[..8].iter().zip(&qpos[1..]) {
            assert!((o - q).abs() < 1e-6, "{o} vs {q}");
        }
        for (o, v) in obs[8..17].iter().zip(&qvel) {
            assert!((o - v).abs() < 1e-6);
        }
        // Torso xpos: the body sits at (0, 0, 0.7) at qpos0, displaced by rootx/rootz.
        assert!((obs[17] - 0.3).abs() < 1e-6 && obs[18].abs() < 1e-6 && (obs[19] - 0.65).abs() < 1e-6);

        let rules = CheetahRules { target: 2.0, dt: 0.05 };
        let mut before = qpos.to_vec();
        before[0] = 0.3 - 0.1; // Δx = 0.1 over 0.05 s: v = 2.
        let (r, done) =
            rules.reward_and_termination(&before, env.physics(), &[1.0, 0.0, 0.0, 0.0, 0.0, -1.0]);
        // rapier state is f32: positions carry ~1e-7 m of rounding, v ~ 1e-6.
        assert!((r + 0.1).abs() < 1e-5, "{r}");
        assert!(!done);
    }

    #[test]
    fn reset_noise_is_seeded_and_bounded() {
        let f = CheetahVel::default();
        let mut a = f.env(3);
        let mut b = f.env(3);
        let oa = a.reset(&mut stream(1, &["reset"]));
        let ob = b.reset(&mut stream(1, &["reset"]));
        assert_eq!(oa, ob);
        assert!(oa[..8].iter().all(|q| q.abs() <= 0.1 + 1e-6));
        assert_ne!(oa, a.reset(&mut stream(2, &["reset"])));
    }
}
