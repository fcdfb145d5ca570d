//! The record of one episode, as the offline datasets store it (docs/dataset.md §2.4).

/// One episode: per-step rows `(s, a, r, s')` plus the end flags the reference does not store.
///
/// Observations are kept as `f32`, the precision of the stored datasets; actions are in agent
/// space `[-1, 1]^A` as the policy emitted them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// Observation before each step, row-major `[T, obs_dim]`.
    pub obs: Vec<f32>,
    /// Agent-space action of each step, row-major `[T, action_dim]`.
    pub actions: Vec<f32>,
    /// Reported (raw, unscaled) reward of each step `[T]`.
    pub rewards: Vec<f32>,
    /// Dense shaping reward of each step `[T]`, for sparse families only (else empty).
    pub dense_rewards: Vec<f32>,
    /// Observation after each step, `[T, obs_dim]`.
    pub next_obs: Vec<f32>,
    /// Ended by the task's own termination rule `[T]`.
    pub terminated: Vec<bool>,
    /// Ended by the time limit `[T]`.
    pub truncated: Vec<bool>,
}

impl Trajectory {
    /// Number of steps.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether the episode has no steps.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Sum of the reported rewards (accumulated in `f64`).
    pub fn total_return(&self) -> f64 {
        self.rewards.iter().map(|&r| f64::from(r)).sum()
    }

    /// Appends one step.
    pub fn push(&mut self, obs: &[f64], action: &[f64], step: &crate::Step) {
        self.obs.extend(obs.iter().map(|&x| x as f32));
        self.actions.extend(action.iter().map(|&x| x as f32));
        self.rewards.push(step.reward as f32);
        if let Some(d) = step.dense_reward {
            self.dense_rewards.push(d as f32);
        }
        self.next_obs.extend(step.obs.iter().map(|&x| x as f32));
        self.terminated.push(step.terminated);
        self.truncated.push(step.truncated);
    }
}
