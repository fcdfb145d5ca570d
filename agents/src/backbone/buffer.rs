//! Per-task offline buffers and the meta-batch sampling of the offline meta-RL backbone
//! (docs/backbone.md §3.1, `MultiTaskReplayBuffer`, `sample_sac`, `sample_context`).

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Which features a context transition carries (docs/backbone.md §3.1, docs/paper-vs-code.md §6.6).
///
/// The reference uses `[s, a, r]` for point, cheetah, ant and humanoid and `[s, a, r, s']` for
/// hopper and walker (`use_next_obs_in_context`); the paper's Figure 2 says `[s, a, r, s']`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextLayout {
    /// Observation width `O`.
    pub obs_dim: usize,
    /// Action width `A`.
    pub action_dim: usize,
    /// Whether `s'` follows `[s, a, r]`.
    pub with_next_obs: bool,
}

impl ContextLayout {
    /// Width `D` of one context row: `O + A + 1`, plus `O` with `s'`.
    pub fn width(&self) -> usize {
        self.obs_dim + self.action_dim + 1 + if self.with_next_obs { self.obs_dim } else { 0 }
    }

    /// Appends one transition as a context row `[s, a, r(, s')]` (raw reward, agent-space action,
    /// docs/backbone.md §3.1 "Rewards in context are raw").
    pub fn push_row(&self, out: &mut Vec<f32>, obs: &[f32], action: &[f32], reward: f32, next_obs: &[f32]) {
        debug_assert_eq!(
            (obs.len(), action.len(), next_obs.len()),
            (self.obs_dim, self.action_dim, self.obs_dim)
        );
        out.extend_from_slice(obs);
        out.extend_from_slice(action);
        out.push(reward);
        if self.with_next_obs {
            out.extend_from_slice(next_obs);
        }
    }
}

/// One task's offline transitions as the backbone trains on them (docs/backbone.md §3.1): row-major `f32`
/// columns and a terminal flag per row.
///
/// The reference marks `terminal = 1` on the last row of every stored trajectory, time-limit ends
/// included (docs/dataset.md §2.5, docs/paper-vs-code.md §6.16); [`TaskBuffer::push`] takes the flag per row so the
/// loader decides (`terminal_on_timeout`).
///
/// Sparse families keep two rewards (docs/methods.md §7): the reported (sparse) one, which contexts
/// see, and optionally a separate critic reward (the dense one, FOCAL's and IDAQ's default) that
/// the SAC batches use instead, set by [`TaskBuffer::with_critic_rewards`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TaskBuffer {
    obs_dim: usize,
    action_dim: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    critic_rewards: Option<Vec<f32>>,
    next_obs: Vec<f32>,
    terminals: Vec<f32>,
    episodes: Vec<Episode>,
}

/// One stored trajectory of a [`TaskBuffer`]: its rows and the collection group it came from
/// (the behaviour checkpoint), for methods that read contiguous sequences (BOReL,
/// docs/methods.md §4.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Episode {
    /// First row.
    pub start: usize,
    /// Rows.
    pub len: usize,
    /// Collection group (checkpoint label); 0 when the loader did not say.
    pub group: u32,
}

impl TaskBuffer {
    /// An empty buffer for `obs_dim`-wide observations and `action_dim`-wide actions.
    pub fn new(obs_dim: usize, action_dim: usize) -> Self {
        Self { obs_dim, action_dim, ..Self::default() }
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether the buffer holds no transition.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// The buffer with `rewards` (one per row) as the rewards of its SAC batches; contexts keep
    /// the reported ones.
    ///
    /// # Panics
    /// If `rewards` does not have one entry per row.
    pub fn with_critic_rewards(mut self, rewards: Vec<f32>) -> Self {
        assert_eq!(rewards.len(), self.len(), "one critic reward per row");
        self.critic_rewards = Some(rewards);
        self
    }

    /// Appends one transition (to a buffer without separate critic rewards).
    ///
    /// # Panics
    /// On a width mismatch, or after [`TaskBuffer::with_critic_rewards`].
    pub fn push(&mut self, obs: &[f32], action: &[f32], reward: f32, next_obs: &[f32], terminal: bool) {
        assert_eq!(obs.len(), self.obs_dim, "observation width");
        assert_eq!(action.len(), self.action_dim, "action width");
        assert_eq!(next_obs.len(), self.obs_dim, "next-observation width");
        assert!(self.critic_rewards.is_none(), "push before setting critic rewards");
        self.obs.extend_from_slice(obs);
        self.actions.extend_from_slice(action);
        self.rewards.push(reward);
        self.next_obs.extend_from_slice(next_obs);
        self.terminals.push(if terminal { 1.0 } else { 0.0 });
    }

    /// Starts a new trajectory of collection `group` at the next pushed row (see
    /// [`TaskBuffer::episodes`]).
    pub fn begin_episode(&mut self, group: u32) {
        self.episodes.push(Episode { start: self.len(), len: 0, group });
    }

    /// The stored trajectories in row order. Without [`TaskBuffer::begin_episode`] marks, a
    /// trajectory ends at each terminal row (and at the last row), all in group 0.
    pub fn episodes(&self) -> Vec<Episode> {
        let mut out = if self.episodes.is_empty() {
            let mut starts = vec![0];
            starts.extend((0..self.len()).filter(|&i| self.terminals[i] > 0.5).map(|i| i + 1));
            starts.into_iter().map(|start| Episode { start, len: 0, group: 0 }).collect()
        } else {
            self.episodes.clone()
        };
        let ends: Vec<usize> = out.iter().skip(1).map(|e| e.start).chain([self.len()]).collect();
        for (e, end) in out.iter_mut().zip(ends) {
            e.len = end - e.start;
        }
        out.retain(|e| e.len > 0);
        out
    }

    /// Observation of row `i`.
    pub fn obs(&self, i: usize) -> &[f32] {
        &self.obs[i * self.obs_dim..(i + 1) * self.obs_dim]
    }

    /// Action of row `i`.
    pub fn action(&self, i: usize) -> &[f32] {
        &self.actions[i * self.action_dim..(i + 1) * self.action_dim]
    }

    /// Reported reward of row `i`: what contexts see.
    pub fn reward(&self, i: usize) -> f32 {
        self.rewards[i]
    }

    /// Reward of row `i` in SAC batches: the critic reward where one is set, else the reported one.
    pub fn critic_reward(&self, i: usize) -> f32 {
        self.critic_rewards.as_ref().map_or(self.rewards[i], |r| r[i])
    }

    /// Next observation of row `i`.
    pub fn next_obs(&self, i: usize) -> &[f32] {
        &self.next_obs[i * self.obs_dim..(i + 1) * self.obs_dim]
    }

    /// Terminal flag of row `i` (1.0 or 0.0).
    pub fn terminal(&self, i: usize) -> f32 {
        self.terminals[i]
    }

    /// `n` row indices i.i.d. uniform with replacement (`random_batch`, docs/backbone.md §3.1).
    ///
    /// # Panics
    /// If the buffer is empty.
    pub fn sample_indices(&self, n: usize, rng: &mut impl Rng) -> Vec<usize> {
        assert!(!self.is_empty(), "cannot sample from an empty task buffer");
        (0..n).map(|_| rng.random_range(0..self.len())).collect()
    }

    /// `n` consecutive row indices from the start of a uniformly drawn trajectory, running on
    /// into the next trajectories (and from the last row back to the first): the contiguous
    /// context a recurrent belief reads (BOReL's offline protocol, docs/methods.md §4.4).
    ///
    /// # Panics
    /// If the buffer is empty.
    pub fn contiguous_indices(&self, n: usize, rng: &mut impl Rng) -> Vec<usize> {
        assert!(!self.is_empty(), "cannot sample from an empty task buffer");
        let episodes = self.episodes();
        let start = episodes[rng.random_range(0..episodes.len())].start;
        (0..n).map(|k| (start + k) % self.len()).collect()
    }

    /// Appends the context rows of `indices` to `out` in `layout`.
    pub fn context_rows(&self, indices: &[usize], layout: &ContextLayout, out: &mut Vec<f32>) {
        for &i in indices {
            layout.push_row(out, self.obs(i), self.action(i), self.reward(i), self.next_obs(i));
        }
    }
}

/// SAC transitions of a meta-batch, task-major: rows `t·B .. (t+1)·B` belong to task `t` (docs/backbone.md §3.1
/// `sample_sac`, shapes `(T, B, ·)` flattened to `(T·B, ·)`).
#[derive(Debug, Clone, PartialEq)]
pub struct SacBatch {
    /// Tasks T.
    pub tasks: usize,
    /// Transitions per task B.
    pub per_task: usize,
    /// `[T·B, O]`.
    pub obs: Vec<f32>,
    /// `[T·B, A]`.
    pub actions: Vec<f32>,
    /// `[T·B]`, raw critic rewards ([`TaskBuffer::critic_reward`]).
    pub rewards: Vec<f32>,
    /// `[T·B, O]`.
    pub next_obs: Vec<f32>,
    /// `[T·B]`, 1.0 where the stored row is terminal.
    pub terminals: Vec<f32>,
    /// `[T·B]`, each row's index in its task's buffer (for per-transition beliefs, BOReL).
    pub rows: Vec<usize>,
}

/// Draws `per_task` transitions with replacement from each of `buffers`, in order (docs/backbone.md §3.1).
pub fn sample_sac(buffers: &[&TaskBuffer], per_task: usize, rng: &mut impl Rng) -> SacBatch {
    let first = buffers.first().expect("a meta-batch needs at least one task");
    let (o, a) = (first.obs_dim, first.action_dim);
    let rows = buffers.len() * per_task;
    let mut b = SacBatch {
        tasks: buffers.len(),
        per_task,
        obs: Vec::with_capacity(rows * o),
        actions: Vec::with_capacity(rows * a),
        rewards: Vec::with_capacity(rows),
        next_obs: Vec::with_capacity(rows * o),
        terminals: Vec::with_capacity(rows),
        rows: Vec::with_capacity(rows),
    };
    for buf in buffers {
        for i in buf.sample_indices(per_task, rng) {
            b.obs.extend_from_slice(buf.obs(i));
            b.actions.extend_from_slice(buf.action(i));
            b.rewards.push(buf.critic_reward(i));
            b.next_obs.extend_from_slice(buf.next_obs(i));
            b.terminals.push(buf.terminal(i));
            b.rows.push(i);
        }
    }
    b
}

/// Context of `per_task` independent transitions from each of `buffers` (docs/backbone.md §3.1 `sample_context`:
/// not a contiguous trajectory), as `[T·N, D]` rows in `layout`.
pub fn sample_context(
    buffers: &[&TaskBuffer],
    per_task: usize,
    layout: &ContextLayout,
    rng: &mut impl Rng,
) -> Vec<f32> {
    let mut out = Vec::with_capacity(buffers.len() * per_task * layout.width());
    for buf in buffers {
        buf.context_rows(&buf.sample_indices(per_task, rng), layout, &mut out);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use omrl_sim::seeding::stream;

    fn buffer(offset: f32) -> TaskBuffer {
        let mut b = TaskBuffer::new(2, 1);
        for k in 0..5 {
            let x = offset + k as f32;
            b.push(&[x, -x], &[0.5], x * 10.0, &[x + 0.5, -x], k == 4);
        }
        b
    }

    #[test]
    fn sac_batch_is_task_major_and_rows_stay_together() {
        let (a, b) = (buffer(0.0), buffer(100.0));
        let batch = sample_sac(&[&a, &b], 3, &mut stream(0, &["t"]));
        assert_eq!((batch.tasks, batch.per_task, batch.rewards.len()), (2, 3, 6));
        for r in 0..6 {
            let x = batch.obs[2 * r];
            assert!((r < 3) == (x < 50.0), "row {r} from the wrong task");
            assert_eq!(batch.rewards[r], x * 10.0);
            assert_eq!(batch.next_obs[2 * r], x + 0.5);
            assert_eq!(batch.terminals[r], if x % 100.0 == 4.0 { 1.0 } else { 0.0 });
            assert_eq!(batch.rows[r] as f32, x % 100.0, "row {r}'s index in its buffer");
        }
    }

    #[test]
    fn critic_rewards_feed_sac_batches_and_contexts_keep_the_reported_ones() {
        let a = buffer(0.0).with_critic_rewards(vec![-1.0; 5]);
        let batch = sample_sac(&[&a], 4, &mut stream(0, &["t"]));
        assert_eq!(batch.rewards, vec![-1.0; 4]);
        let mut out = Vec::new();
        a.context_rows(&[2], &ContextLayout { obs_dim: 2, action_dim: 1, with_next_obs: false }, &mut out);
        assert_eq!(out[3], 20.0);
    }

    #[test]
    fn episodes_come_from_marks_or_else_from_terminals() {
        let mut two = buffer(0.0);
        for k in 0..3 {
            two.push(&[0.0, 0.0], &[0.5], 0.0, &[0.0, 0.0], k == 2);
        }
        let lens =
            |b: &TaskBuffer| b.episodes().iter().map(|e| (e.start, e.len, e.group)).collect::<Vec<_>>();
        assert_eq!(lens(&two), vec![(0, 5, 0), (5, 3, 0)]);
        let mut marked = TaskBuffer::new(1, 1);
        for (group, len) in [(7, 2), (7, 3), (9, 1)] {
            marked.begin_episode(group);
            for _ in 0..len {
                marked.push(&[0.0], &[0.0], 0.0, &[0.0], false);
            }
        }
        marked.begin_episode(9);
        assert_eq!(lens(&marked), vec![(0, 2, 7), (2, 3, 7), (5, 1, 9)]);
        for seed in 0..20 {
            let rows = marked.contiguous_indices(4, &mut stream(seed, &["c"]));
            assert!([vec![0, 1, 2, 3], vec![2, 3, 4, 5], vec![5, 0, 1, 2]].contains(&rows), "{rows:?}");
        }
    }

    #[test]
    fn context_rows_follow_the_layout() {
        let a = buffer(0.0);
        let mut out = Vec::new();
        let sar = ContextLayout { obs_dim: 2, action_dim: 1, with_next_obs: false };
        a.context_rows(&[3], &sar, &mut out);
        assert_eq!(out, vec![3.0, -3.0, 0.5, 30.0]);
        let sars = ContextLayout { with_next_obs: true, ..sar };
        assert_eq!(sars.width(), 6);
        let ctx = sample_context(&[&a, &a], 4, &sars, &mut stream(1, &["c"]));
        assert_eq!(ctx.len(), 2 * 4 * 6);
    }
}
