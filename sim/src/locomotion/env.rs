//! The one [`Env`] all locomotion families share: a [`Physics`] backend plus a task's rules for
//! reset, observation, reward and termination (docs/families.md §1.0, §1.2, §1.5, §1.6).

use std::fmt::Debug;
use std::sync::Arc;

use rand::RngCore;

use crate::model::Physics;
use crate::{ActionBox, Env, Step};

/// What makes a locomotion task: written once against MuJoCo-layout state, so it runs on any
/// backend.
pub trait TaskRules: Send + Sync + Debug {
    /// Observation dimension.
    fn obs_dim(&self) -> usize;
    /// The episode's initial `(qpos, qvel)`, drawn from `rng` around the model pose.
    fn initial_state(&self, physics: &dyn Physics, rng: &mut dyn RngCore) -> (Vec<f64>, Vec<f64>);
    /// The observation of the current state.
    fn observe(&self, physics: &dyn Physics) -> Vec<f64>;
    /// The reward of a step from `qpos_before` with env-space action `action`, and whether the
    /// task's own rule ends the episode.
    fn reward_and_termination(
        &self,
        qpos_before: &[f64],
        physics: &dyn Physics,
        action: &[f64],
    ) -> (f64, bool);
}

/// A locomotion task instance: `physics` driven through `rules`, with the reference's action
/// normalisation and step counter.
#[derive(Clone)]
pub struct LocoEnv {
    physics: Box<dyn Physics>,
    rules: Arc<dyn TaskRules>,
    action_box: ActionBox,
    horizon: usize,
    t: usize,
    action: Vec<f64>,
}

impl LocoEnv {
    /// An env over `physics` (already configured for the task) with `rules`; the action box is
    /// the motors' control ranges.
    pub fn new(physics: Box<dyn Physics>, rules: Arc<dyn TaskRules>, horizon: usize) -> Self {
        let m = physics.model();
        let action_box = ActionBox {
            low: m.motors.iter().map(|x| x.ctrlrange[0]).collect(),
            high: m.motors.iter().map(|x| x.ctrlrange[1]).collect(),
        };
        let action = vec![0.0; action_box.dim()];
        Self { physics, rules, action_box, horizon, t: 0, action }
    }

    /// The backend, for inspecting state.
    pub fn physics(&self) -> &dyn Physics {
        self.physics.as_ref()
    }

    /// The task's rules (shared, so another backend can run the same task).
    pub fn rules(&self) -> Arc<dyn TaskRules> {
        self.rules.clone()
    }

    /// Sets the state directly (clamped into joint limits) without touching the step counter;
    /// returns the observation. For tests and cross-checks.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Vec<f64> {
        self.physics.set_state(qpos, qvel);
        self.rules.observe(self.physics.as_ref())
    }
}

impl Env for LocoEnv {
    fn obs_dim(&self) -> usize {
        self.rules.obs_dim()
    }

    fn action_dim(&self) -> usize {
        self.action_box.dim()
    }

    fn horizon(&self) -> usize {
        self.horizon
    }

    fn reset(&mut self, rng: &mut dyn RngCore) -> Vec<f64> {
        let (qpos, qvel) = self.rules.initial_state(self.physics.as_ref(), rng);
        self.t = 0;
        self.set_state(&qpos, &qvel)
    }

    fn step(&mut self, action: &[f64]) -> Step {
        self.action_box.to_env_into(action, &mut self.action);
        let before = self.physics.qpos().to_vec();
        self.physics.step(&self.action);
        self.t += 1;
        let (reward, terminated) =
            self.rules.reward_and_termination(&before, self.physics.as_ref(), &self.action);
        Step {
            obs: self.rules.observe(self.physics.as_ref()),
            reward,
            dense_reward: None,
            terminated,
            truncated: self.t >= self.horizon,
        }
    }

    fn clone_box(&self) -> Box<dyn Env> {
        Box::new(self.clone())
    }
}

/// `‖a‖²`.
pub fn sq_norm(a: &[f64]) -> f64 {
    a.iter().map(|x| x * x).sum()
}
