//! From a dataset store to the backbone's per-task buffers, selecting data as the reference's
//! `init_buffer` does (docs/dataset.md §2.5): the stochastic episodes of the checkpoints in
//! `range(start, stop, step)`, the first `n_trj` of each, and a terminal flag per row.

use std::collections::{BTreeMap, BTreeSet};

use anyhow::{Context, bail};
use omrl_agents::backbone::{CriticReward, MetaConfig, TaskBuffer};
use serde::{Deserialize, Serialize};

use crate::store::{Store, TaskData};

/// The train and test tasks' buffers of one run.
#[derive(Debug, Clone)]
pub struct MetaData {
    /// Train task indices, in the family split's order.
    pub train_tasks: Vec<usize>,
    /// Their buffers, in the same order.
    pub train: Vec<TaskBuffer>,
    /// Test task indices.
    pub test_tasks: Vec<usize>,
    /// Buffers of the test tasks (the offline protocol's context source, docs/protocols.md §4.4).
    pub test: BTreeMap<usize, TaskBuffer>,
    /// What was selected, for the run record.
    pub summary: DataSummary,
}

/// What [`load`] selected, recorded in `run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataSummary {
    /// Checkpoint labels used.
    pub checkpoints: Vec<u32>,
    /// Fewest and most episodes used per (task, checkpoint).
    pub episodes_per_checkpoint: [usize; 2],
    /// Transitions per task: fewest and most.
    pub transitions_per_task: [usize; 2],
}

/// One task's selected rows as a [`TaskBuffer`] (on a sparse family with the dense rewards as
/// critic rewards unless `cfg.critic_reward` says sparse, docs/methods.md §7); returns it with the
/// per-checkpoint episode counts.
fn select(data: &TaskData, labels: &BTreeSet<u32>, cfg: &MetaConfig) -> (TaskBuffer, BTreeMap<u32, usize>) {
    let (o, a) = (data.obs_dim, data.action_dim);
    let mut buffer = TaskBuffer::new(o, a);
    let mut critic = Vec::new();
    let mut episodes: BTreeMap<u32, BTreeSet<u32>> = BTreeMap::new();
    let mut previous = None;
    for i in 0..data.len() {
        let label = data.checkpoint[i];
        if data.deterministic[i] || !labels.contains(&label) {
            continue;
        }
        let seen = episodes.entry(label).or_default();
        if !seen.contains(&data.episode[i]) && seen.len() == cfg.episodes_per_checkpoint {
            continue;
        }
        seen.insert(data.episode[i]);
        if previous != Some((label, data.episode[i])) {
            buffer.begin_episode(label);
            previous = Some((label, data.episode[i]));
        }
        let last = i + 1 == data.len() || data.episode[i + 1] != data.episode[i];
        let terminal = if cfg.terminal_on_timeout { last } else { data.terminated[i] };
        buffer.push(
            &data.obs[i * o..(i + 1) * o],
            &data.actions[i * a..(i + 1) * a],
            data.rewards[i],
            &data.next_obs[i * o..(i + 1) * o],
            terminal,
        );
        if let Some(dense) = &data.dense_rewards {
            critic.push(dense[i]);
        }
    }
    if data.dense_rewards.is_some() && cfg.critic_reward == CriticReward::Dense {
        buffer = buffer.with_critic_rewards(critic);
    }
    (buffer, episodes.into_iter().map(|(k, v)| (k, v.len())).collect())
}

/// Loads the store's train and test tasks with `cfg`'s data selection. Errors name the store
/// and say what is missing (a task, or checkpoints the config asks for that the store lacks).
pub fn load(store: &Store, cfg: &MetaConfig) -> anyhow::Result<MetaData> {
    let dir = store.dir().display().to_string();
    let m = store.manifest();
    let wanted: BTreeSet<u32> = cfg.checkpoint_labels().into_iter().collect();
    let per_task = |task: usize| -> anyhow::Result<(TaskBuffer, BTreeMap<u32, usize>)> {
        let data = store.load_task(task).with_context(|| format!("dataset {dir}"))?;
        let present: BTreeSet<u32> = data.checkpoint.iter().copied().collect();
        let (buffer, counts) = select(&data, &wanted, cfg);
        if buffer.is_empty() {
            bail!(
                "dataset {dir}, task {task}: no stochastic episode at the configured checkpoints {:?} \
                 (range {:?}); the store has labels {:?}",
                wanted,
                cfg.checkpoints,
                present
            );
        }
        Ok((buffer, counts))
    };
    let mut episode_counts = Vec::new();
    let mut sizes = Vec::new();
    let mut used = BTreeSet::new();
    let mut train = Vec::new();
    for &task in &m.split.train {
        let (b, counts) = per_task(task)?;
        sizes.push(b.len());
        episode_counts.extend(counts.values().copied());
        used.extend(counts.keys().copied());
        train.push(b);
    }
    let mut test = BTreeMap::new();
    for &task in &m.split.test {
        let (b, counts) = per_task(task)?;
        sizes.push(b.len());
        episode_counts.extend(counts.values().copied());
        test.insert(task, b);
    }
    let range = |v: &[usize]| [v.iter().copied().min().unwrap_or(0), v.iter().copied().max().unwrap_or(0)];
    Ok(MetaData {
        train_tasks: m.split.train.clone(),
        train,
        test_tasks: m.split.test.clone(),
        test,
        summary: DataSummary {
            checkpoints: used.into_iter().collect(),
            episodes_per_checkpoint: range(&episode_counts),
            transitions_per_task: range(&sizes),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use omrl_sim::Trajectory;

    fn episode(len: usize, terminated_early: bool, x: f32) -> Trajectory {
        sparse_episode(len, terminated_early, x, None)
    }

    /// An episode with reward −1, or 0 with dense reward `dense` for a sparse family.
    fn sparse_episode(len: usize, terminated_early: bool, x: f32, dense: Option<f64>) -> Trajectory {
        let mut t = Trajectory::default();
        for k in 0..len {
            let done = terminated_early && k + 1 == len;
            let step = omrl_sim::Step {
                obs: vec![f64::from(x), k as f64 + 1.0],
                reward: if dense.is_some() { 0.0 } else { -1.0 },
                dense_reward: dense,
                terminated: done,
                truncated: !done && k + 1 == len,
            };
            t.push(&[f64::from(x), k as f64], &[0.5], &step);
        }
        t
    }

    fn task() -> TaskData {
        let mut d = TaskData::new(2, 1, false);
        for label in [100u32, 200, 300] {
            d.push_episode(&episode(3, false, label as f32), label, true);
            for e in 0..3 {
                d.push_episode(&episode(3, e == 1, label as f32 + e as f32), label, false);
            }
        }
        d
    }

    fn cfg(range: [u32; 3], episodes: usize, terminal_on_timeout: bool) -> MetaConfig {
        let mut c = MetaConfig::reference("point-robot").unwrap();
        c.checkpoints = range;
        c.episodes_per_checkpoint = episodes;
        c.terminal_on_timeout = terminal_on_timeout;
        c
    }

    #[test]
    fn selection_takes_the_first_stochastic_episodes_of_the_range() {
        let c = cfg([200, 400, 100], 2, true);
        let labels = c.checkpoint_labels().into_iter().collect();
        let (b, counts) = select(&task(), &labels, &c);
        assert_eq!(counts, BTreeMap::from([(200, 2), (300, 2)]));
        assert_eq!(b.len(), 2 * 2 * 3);
        let first_obs: Vec<f32> = (0..b.len()).step_by(3).map(|i| b.obs(i)[0]).collect();
        assert_eq!(first_obs, vec![200.0, 201.0, 300.0, 301.0]);
        // terminal_on_timeout: the last row of every episode.
        let terminals: Vec<f32> = (0..b.len()).map(|i| b.terminal(i)).collect();
        assert_eq!(terminals, [0.0, 0.0, 1.0].repeat(4));
        // Each selected episode is one stored trajectory of its checkpoint.
        let episodes: Vec<(usize, usize, u32)> =
            b.episodes().iter().map(|e| (e.start, e.len, e.group)).collect();
        assert_eq!(episodes, vec![(0, 3, 200), (3, 3, 200), (6, 3, 300), (9, 3, 300)]);
    }

    #[test]
    fn sparse_data_trains_the_critic_on_the_dense_reward_unless_asked_otherwise() {
        let mut d = TaskData::new(2, 1, true);
        d.push_episode(&sparse_episode(3, false, 100.0, Some(-1.5)), 100, false);
        let mut c = cfg([100, 200, 100], 1, true);
        let labels = c.checkpoint_labels().into_iter().collect();
        let (b, _) = select(&d, &labels, &c);
        assert_eq!((b.reward(0), b.critic_reward(0)), (0.0, -1.5));
        c.critic_reward = CriticReward::Sparse;
        let (b, _) = select(&d, &labels, &c);
        assert_eq!((b.reward(0), b.critic_reward(0)), (0.0, 0.0));
    }

    #[test]
    fn without_timeout_terminals_only_true_terminations_count() {
        let c = cfg([100, 200, 100], 3, false);
        let labels = c.checkpoint_labels().into_iter().collect();
        let (b, _) = select(&task(), &labels, &c);
        let terminals: Vec<f32> = (0..b.len()).map(|i| b.terminal(i)).collect();
        assert_eq!(terminals, vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    }
}
