//! The SAC replay buffer (docs/dataset.md §2.3: capacity = `num_train_steps`; pytorch_sac's
//! `ReplayBuffer`, uniform sampling with replacement).

use rand::Rng;

/// A ring buffer of transitions `(s, a, r, s', not_done_no_max)` stored as `f32`, the precision
/// the networks train in.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    obs_dim: usize,
    action_dim: usize,
    capacity: usize,
    len: usize,
    next: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    not_done_no_max: Vec<f32>,
}

/// A minibatch in row-major `f32` arrays, ready to become tensors.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Number of transitions B.
    pub size: usize,
    /// `[B, obs_dim]`.
    pub obs: Vec<f32>,
    /// `[B, action_dim]`.
    pub actions: Vec<f32>,
    /// `[B]`.
    pub rewards: Vec<f32>,
    /// `[B, obs_dim]`.
    pub next_obs: Vec<f32>,
    /// `[B]`: 0 where the episode terminated by its own rule, 1 elsewhere (time-limit ends
    /// bootstrap, docs/dataset.md §2.2 `not_done_no_max`).
    pub not_done_no_max: Vec<f32>,
}

impl ReplayBuffer {
    /// An empty buffer holding at most `capacity` transitions (the oldest are overwritten).
    ///
    /// # Panics
    /// If `capacity` is 0.
    pub fn new(obs_dim: usize, action_dim: usize, capacity: usize) -> Self {
        assert!(capacity > 0, "a replay buffer needs a positive capacity");
        Self {
            obs_dim,
            action_dim,
            capacity,
            len: 0,
            next: 0,
            obs: vec![0.0; capacity * obs_dim],
            actions: vec![0.0; capacity * action_dim],
            rewards: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            not_done_no_max: vec![0.0; capacity],
        }
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no transition is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action dimension.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Stores one transition. `terminated` and `truncated` are the env's end flags; as in
    /// pytorch_sac's `done_no_max`, a step that reaches the time limit is never a terminal for
    /// the critic, even if the task's own rule fired on the same step.
    pub fn push(
        &mut self,
        obs: &[f64],
        action: &[f64],
        reward: f64,
        next_obs: &[f64],
        terminated: bool,
        truncated: bool,
    ) {
        let (o, a, i) = (self.obs_dim, self.action_dim, self.next);
        assert!(
            obs.len() == o && next_obs.len() == o && action.len() == a,
            "transition has the wrong dimensions"
        );
        let put = |dst: &mut [f32], src: &[f64]| dst.iter_mut().zip(src).for_each(|(d, &s)| *d = s as f32);
        put(&mut self.obs[i * o..(i + 1) * o], obs);
        put(&mut self.actions[i * a..(i + 1) * a], action);
        put(&mut self.next_obs[i * o..(i + 1) * o], next_obs);
        self.rewards[i] = reward as f32;
        self.not_done_no_max[i] = if terminated && !truncated { 0.0 } else { 1.0 };
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// `size` transitions drawn uniformly with replacement (pytorch_sac's `np.random.randint`).
    ///
    /// # Panics
    /// If the buffer is empty.
    pub fn sample(&self, size: usize, rng: &mut impl Rng) -> Batch {
        assert!(!self.is_empty(), "cannot sample from an empty replay buffer");
        let (o, a) = (self.obs_dim, self.action_dim);
        let mut batch = Batch {
            size,
            obs: Vec::with_capacity(size * o),
            actions: Vec::with_capacity(size * a),
            rewards: Vec::with_capacity(size),
            next_obs: Vec::with_capacity(size * o),
            not_done_no_max: Vec::with_capacity(size),
        };
        for _ in 0..size {
            let i = rng.random_range(0..self.len);
            batch.obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            batch.actions.extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            batch.next_obs.extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            batch.rewards.push(self.rewards[i]);
            batch.not_done_no_max.push(self.not_done_no_max[i]);
        }
        batch
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use omrl_sim::seeding::stream;

    #[test]
    fn ring_overwrites_oldest_and_flags_follow_time_limit_bootstrapping() {
        let mut b = ReplayBuffer::new(1, 1, 3);
        for k in 0..5 {
            let x = f64::from(k);
            b.push(&[x], &[-x], 10.0 * x, &[x + 1.0], k == 3, k == 4);
        }
        assert_eq!(b.len(), 3);
        // Slots hold k = 3, 4, 2 (ring order); sample until every slot was seen.
        let s = b.sample(200, &mut stream(0, &["b"]));
        let mut seen: Vec<(f32, f32)> = s.obs.iter().zip(&s.not_done_no_max).map(|(&o, &d)| (o, d)).collect();
        seen.sort_by(|x, y| x.partial_cmp(y).unwrap());
        seen.dedup();
        assert_eq!(seen, vec![(2.0, 1.0), (3.0, 0.0), (4.0, 1.0)]);
        for i in 0..s.size {
            assert_eq!(s.rewards[i], 10.0 * s.obs[i]);
            assert_eq!(s.actions[i], -s.obs[i]);
            assert_eq!(s.next_obs[i], s.obs[i] + 1.0);
        }
    }

    #[test]
    fn a_time_limit_end_bootstraps_even_if_terminated() {
        let mut b = ReplayBuffer::new(1, 1, 1);
        b.push(&[0.0], &[0.0], 0.0, &[0.0], true, true);
        assert_eq!(b.sample(1, &mut stream(0, &["b"])).not_done_no_max, vec![1.0]);
    }
}
