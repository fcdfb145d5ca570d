//! Task families: 40 tasks, their parameters and the train/test split (docs/families.md §1.0).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::Env;

/// The parameters that define one task, by name (e.g. `goal = [x, y]`, `target_velocity = [v]`,
/// `body_mass = [...]`). Recorded in dataset manifests so a store is self-describing.
pub type TaskParams = BTreeMap<String, Vec<f64>>;

/// A partition of a family's task indices into meta-train and meta-test tasks.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TaskSplit {
    /// Meta-train task indices, ascending.
    pub train: Vec<usize>,
    /// Meta-test task indices, ascending.
    pub test: Vec<usize>,
}

impl TaskSplit {
    /// The reference's interleaved split (docs/families.md §1.0, `interpolation: true`):
    /// `gap = n_train / n_test + 1`, test = `{0, gap, 2·gap, …} + gap / 2`, train = the rest.
    /// For 40 tasks: test `[2, 6, …, 38]`, the other 30 train.
    pub fn interleaved(n_tasks: usize, n_test: usize) -> Self {
        let n_train = n_tasks - n_test;
        let gap = n_train / n_test + 1;
        let test: Vec<usize> = (0..n_test).map(|i| i * gap + gap / 2).collect();
        let train = (0..n_tasks).filter(|t| !test.contains(t)).collect();
        Self { train, test }
    }

    /// Checks that the split only names tasks `< n_tasks`, with no task in both halves and no
    /// repeats; returns a description of the first problem.
    pub fn validate(&self, n_tasks: usize) -> Result<(), String> {
        let mut seen = vec![false; n_tasks];
        for (half, tasks) in [("train", &self.train), ("test", &self.test)] {
            for &t in tasks {
                if t >= n_tasks {
                    return Err(format!("{half} task {t} is out of range (the family has {n_tasks} tasks)"));
                }
                if seen[t] {
                    return Err(format!("task {t} appears twice in the split"));
                }
                seen[t] = true;
            }
        }
        Ok(())
    }
}

/// A per-step measure of how well a behaviour policy does its task, recovered exactly from a
/// stored transition's reward and agent-space action (dataset reports, issue 5: "the cheetah
/// tracks its target velocity", "hopper and walker move forward").
#[derive(Debug, Clone, Copy)]
pub struct BehaviourMetric {
    /// Column name, e.g. `abs(v − v*)` (no `|`: it heads Markdown table columns).
    pub name: &'static str,
    /// The value of one step from `(reward, action)`.
    pub per_step: fn(f64, &[f32]) -> f64,
}

/// `‖a‖²` of an agent-space action.
pub fn action_sq_norm(action: &[f32]) -> f64 {
    action.iter().map(|&x| f64::from(x) * f64::from(x)).sum()
}

/// A family of related tasks sharing dimensions and dynamics structure (docs/families.md §1).
pub trait TaskFamily: Send + Sync {
    /// Registry name, e.g. `point-robot`.
    fn name(&self) -> &str;
    /// One line saying what varies across tasks.
    fn description(&self) -> &str;
    /// Observation dimension.
    fn obs_dim(&self) -> usize;
    /// Action dimension (agent space `[-1, 1]^A`).
    fn action_dim(&self) -> usize;
    /// Episode length limit.
    fn horizon(&self) -> usize;
    /// Seconds of simulated time per env step, for families with physics (`None` otherwise).
    fn dt(&self) -> Option<f64> {
        None
    }
    /// Number of tasks (40 for every reference family).
    fn num_tasks(&self) -> usize;
    /// The parameters of task `task` (`task < num_tasks()`).
    fn task_params(&self, task: usize) -> TaskParams;
    /// The family's default train/test split (the reference's, unless the family says otherwise).
    fn split(&self) -> TaskSplit;
    /// Whether the reported reward is sparse, so steps also carry a dense reward.
    fn is_sparse(&self) -> bool {
        false
    }
    /// The family's behaviour metric, where its reward determines one (`None` otherwise).
    fn behaviour_metric(&self) -> Option<BehaviourMetric> {
        None
    }
    /// Where the family knowingly departs from what its reward or observation formula says (one
    /// line each, for `omrl envs`); none by default.
    fn caveats(&self) -> &[&'static str] {
        &[]
    }
    /// What the reference sets for this family around the env: collection schedule, meta-test
    /// budget, IDAQ's values, meta-training config ([`crate::reference`]).
    fn reference(&self) -> crate::FamilyReference;
    /// A fresh environment for task `task`; call [`Env::reset`] before stepping.
    ///
    /// # Panics
    /// If `task >= num_tasks()`; validate task lists first.
    fn make_env(&self, task: usize) -> Box<dyn Env>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_split_matches_spec() {
        let s = TaskSplit::interleaved(40, 10);
        assert_eq!(s.test, vec![2, 6, 10, 14, 18, 22, 26, 30, 34, 38]);
        assert_eq!(s.train.len(), 30);
        assert_eq!(&s.train[..6], &[0, 1, 3, 4, 5, 7]);
        assert_eq!(s.train.last(), Some(&39));
        s.validate(40).unwrap();
    }

    #[test]
    fn validation_names_the_problem() {
        let s = TaskSplit { train: vec![0, 1], test: vec![1] };
        assert!(s.validate(40).unwrap_err().contains("task 1 appears twice"));
        let s = TaskSplit { train: vec![40], test: vec![] };
        assert!(s.validate(40).unwrap_err().contains("out of range"));
    }
}
