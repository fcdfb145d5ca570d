//! The single-task environment API (docs/families.md §1.0).

use rand::RngCore;

/// The outcome of one [`Env::step`].
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Observation after the step.
    pub obs: Vec<f64>,
    /// The task's reward: what returns are reported in (the sparse value for sparse families).
    pub reward: f64,
    /// The dense shaping reward, for families whose reported reward is sparse
    /// (docs/methods.md §7: the critic may train on it); `None` for dense families.
    pub dense_reward: Option<f64>,
    /// The episode ended by the task's own rule (a fall, say), not by the time limit.
    pub terminated: bool,
    /// The episode ended because the step counter reached the family's horizon.
    pub truncated: bool,
}

/// One task instance of a [`crate::TaskFamily`], with explicit state.
///
/// Contract (Gymnasium semantics): call [`Env::reset`] before the first step and after any step
/// with `terminated || truncated`. All randomness comes from the `rng` passed to `reset`, so a
/// rollout is a pure function of the RNG state and the actions.
pub trait Env: Send {
    /// Observation dimension.
    fn obs_dim(&self) -> usize;
    /// Action dimension (agent space `[-1, 1]^A`).
    fn action_dim(&self) -> usize;
    /// Episode length limit; `truncated` is set on the step that reaches it.
    fn horizon(&self) -> usize;
    /// Starts an episode and returns the first observation.
    fn reset(&mut self, rng: &mut dyn RngCore) -> Vec<f64>;
    /// Advances one step with an agent-space action (length [`Env::action_dim`]); components
    /// outside `[-1, 1]` are clipped after scaling, as the reference's `NormalizedBoxEnv` does.
    fn step(&mut self, action: &[f64]) -> Step;
    /// A boxed copy with the same state (envs are cheap to clone).
    fn clone_box(&self) -> Box<dyn Env>;
}

impl Clone for Box<dyn Env> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// The inner env's action bounds and the map from agent space `[-1, 1]^A` into them.
///
/// docs/families.md §1.0 (`NormalizedBoxEnv`): `a_env = lb + (a + 1)·½·(ub − lb)`, then
/// clipped to `[lb, ub]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionBox {
    /// Lower bound per action component.
    pub low: Vec<f64>,
    /// Upper bound per action component.
    pub high: Vec<f64>,
}

impl ActionBox {
    /// A box with the same bounds `[low, high]` on every one of `dim` components.
    pub fn uniform(dim: usize, low: f64, high: f64) -> Self {
        Self { low: vec![low; dim], high: vec![high; dim] }
    }

    /// Number of action components.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Maps an agent-space action into the inner env's bounds, writing into `out`.
    ///
    /// # Panics
    /// If `action` or `out` do not have [`ActionBox::dim`] components: that is a caller bug.
    pub fn to_env_into(&self, action: &[f64], out: &mut [f64]) {
        assert_eq!(action.len(), self.dim(), "action has the wrong dimension");
        assert_eq!(out.len(), self.dim(), "output has the wrong dimension");
        for (i, (&a, o)) in action.iter().zip(out.iter_mut()).enumerate() {
            let (lb, ub) = (self.low[i], self.high[i]);
            *o = (lb + (a + 1.0) * 0.5 * (ub - lb)).clamp(lb, ub);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_matches_normalized_box_env() {
        let b = ActionBox::uniform(3, -0.1, 0.1);
        let mut out = [0.0; 3];
        b.to_env_into(&[-1.0, 0.5, 1.0], &mut out);
        assert!((out[0] + 0.1).abs() < 1e-15);
        assert!((out[1] - 0.05).abs() < 1e-15);
        assert!((out[2] - 0.1).abs() < 1e-15);
    }

    #[test]
    fn out_of_range_actions_are_clipped() {
        let b = ActionBox { low: vec![-0.4, 0.0], high: vec![0.4, 2.0] };
        let mut out = [0.0; 2];
        b.to_env_into(&[3.0, -7.0], &mut out);
        assert_eq!(out, [0.4, 0.0]);
    }
}
