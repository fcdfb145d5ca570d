//! The one [`TaskFamily`] all locomotion families share (docs/families.md §1.0): a robot
//! description on a [`Backend`], 40 tasks of 200 steps with the reference's interleaved split,
//! and a [`LocomotionTasks`] value that says what the family itself decides: its name, its tasks'
//! rules and physical parameters, the reference's settings around it and its behaviour metric.
//! Each family module is that value plus its constants, so what every family repeats is written
//! here once.

use std::fmt::Debug;
use std::sync::Arc;

use super::env::{LocoEnv, TaskRules};
use super::{Backend, make_physics};
use crate::model::{ModelDesc, PhysParams};
use crate::{BehaviourMetric, Env, FamilyReference, TaskFamily, TaskParams, TaskSplit};

/// Tasks per locomotion family (every reference family has 40).
pub const NUM_TASKS: usize = 40;
/// Episode length of every locomotion family (the reference's multitask wrappers force 200).
pub const HORIZON: usize = 200;
/// Meta-test tasks of the interleaved split (docs/families.md §1.0).
pub const NUM_TEST_TASKS: usize = 10;

/// What one locomotion family decides; [`LocoFamily`] does the rest of [`TaskFamily`].
pub trait LocomotionTasks: Debug + Send + Sync {
    /// Registry name, e.g. `cheetah-vel`.
    fn name(&self) -> &'static str;
    /// One line saying what varies across tasks.
    fn description(&self) -> &'static str;
    /// What the reference sets around the env ([`TaskFamily::reference`]).
    fn reference(&self) -> FamilyReference;
    /// The per-step behaviour metric ([`TaskFamily::behaviour_metric`]).
    fn behaviour_metric(&self) -> BehaviourMetric;
    /// The parameters of task `task`, as recorded in dataset manifests.
    fn task_params(&self, task: usize) -> TaskParams;
    /// The reset, observation, reward and termination of task `task`.
    fn rules(&self, task: usize) -> Arc<dyn TaskRules>;
    /// The physical parameters task `task` runs with.
    fn physics_params(&self, task: usize) -> &PhysParams;
    /// [`TaskFamily::caveats`]; none by default.
    fn caveats(&self) -> &'static [&'static str] {
        &[]
    }
}

/// A locomotion family: `model` on `backend`, with the tasks `tasks` describes.
#[derive(Debug, Clone)]
pub struct LocoFamily<T> {
    model: Arc<ModelDesc>,
    backend: Backend,
    tasks: T,
}

impl<T: LocomotionTasks> LocoFamily<T> {
    /// The family of `tasks` over `model`, run on `backend`.
    pub(super) fn build(model: Arc<ModelDesc>, tasks: T, backend: Backend) -> Self {
        Self { model, backend, tasks }
    }

    /// The robot's description.
    pub fn model(&self) -> &Arc<ModelDesc> {
        &self.model
    }

    /// What the family decides (its task table and rules).
    pub fn tasks(&self) -> &T {
        &self.tasks
    }

    /// A concrete env for task `task`.
    ///
    /// # Panics
    /// If `task >= NUM_TASKS`.
    pub fn env(&self, task: usize) -> LocoEnv {
        let physics = make_physics(&self.model, self.tasks.physics_params(task), self.backend);
        LocoEnv::new(physics, self.tasks.rules(task), HORIZON)
    }
}

impl<T: LocomotionTasks> TaskFamily for LocoFamily<T> {
    fn name(&self) -> &str {
        self.tasks.name()
    }
    fn description(&self) -> &str {
        self.tasks.description()
    }
    fn obs_dim(&self) -> usize {
        self.tasks.rules(0).obs_dim()
    }
    fn action_dim(&self) -> usize {
        self.model.motors.len()
    }
    fn horizon(&self) -> usize {
        HORIZON
    }
    fn dt(&self) -> Option<f64> {
        Some(self.model.dt())
    }
    fn num_tasks(&self) -> usize {
        NUM_TASKS
    }
    fn task_params(&self, task: usize) -> TaskParams {
        self.tasks.task_params(task)
    }
    fn split(&self) -> TaskSplit {
        TaskSplit::interleaved(NUM_TASKS, NUM_TEST_TASKS)
    }
    fn behaviour_metric(&self) -> Option<BehaviourMetric> {
        Some(self.tasks.behaviour_metric())
    }
    fn reference(&self) -> FamilyReference {
        self.tasks.reference()
    }
    fn caveats(&self) -> &[&'static str] {
        self.tasks.caveats()
    }
    fn make_env(&self, task: usize) -> Box<dyn Env> {
        Box::new(self.env(task))
    }
}
