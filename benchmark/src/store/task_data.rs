//! One task's offline data: the per-transition columns and their safetensors encoding
//! (issue 2 format; the reference's per-episode `.npy` rows of docs/dataset.md §2.4 plus the
//! flags it does not store).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use omrl_sim::Trajectory;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use super::error::StoreError;

/// The per-file metadata, stored as one JSON string under the safetensors `__metadata__` key
/// `omrl` (a single key keeps the header bytes deterministic).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskFileMeta {
    /// Store schema version.
    pub schema_version: u32,
    /// Family name.
    pub family: String,
    /// Task index.
    pub task: usize,
    /// sha256 of the manifest's generator section: ties the file to the run that made it.
    pub generator_sha256: String,
}

/// Parses a store safetensors file (a task's data or its policies) and its `omrl` header.
pub(super) fn parse_store_file<'a>(
    bytes: &'a [u8],
    path: &Path,
) -> Result<(SafeTensors<'a>, TaskFileMeta), StoreError> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| StoreError::malformed(path, e))?;
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| StoreError::malformed(path, e))?;
    let meta_json = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get("omrl"))
        .ok_or_else(|| StoreError::malformed(path, "no `omrl` metadata in the safetensors header"))?;
    let meta: TaskFileMeta = serde_json::from_str(meta_json)
        .map_err(|e| StoreError::malformed(path, format!("`omrl` metadata: {e}")))?;
    Ok((st, meta))
}

/// All transitions of one task, column by column, in collection order (checkpoint by checkpoint;
/// within one, the deterministic episodes, then the stochastic ones).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TaskData {
    /// Observation dimension `O`.
    pub obs_dim: usize,
    /// Action dimension `A`.
    pub action_dim: usize,
    /// `[N, O]` observations.
    pub obs: Vec<f32>,
    /// `[N, A]` agent-space actions in `[-1, 1]`.
    pub actions: Vec<f32>,
    /// `[N]` raw reported rewards.
    pub rewards: Vec<f32>,
    /// `[N]` dense rewards, present only for sparse families.
    pub dense_rewards: Option<Vec<f32>>,
    /// `[N, O]` next observations.
    pub next_obs: Vec<f32>,
    /// `[N]` ended by the task's termination rule.
    pub terminated: Vec<bool>,
    /// `[N]` ended by the time limit.
    pub truncated: Vec<bool>,
    /// `[N]` episode index within this task (0, 1, …).
    pub episode: Vec<u32>,
    /// `[N]` checkpoint label of the behaviour policy (docs/dataset.md §2.3).
    pub checkpoint: Vec<u32>,
    /// `[N]` true for the deterministic-policy episodes, false for the stochastic ones.
    pub deterministic: Vec<bool>,
}

/// Element type of a stored column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnKind {
    /// Little-endian `f32`.
    F32,
    /// Little-endian `u32`.
    U32,
    /// One byte, 0 or 1.
    Bool,
}

impl ColumnKind {
    /// The safetensors dtype.
    pub fn dtype(self) -> Dtype {
        match self {
            ColumnKind::F32 => Dtype::F32,
            ColumnKind::U32 => Dtype::U32,
            ColumnKind::Bool => Dtype::BOOL,
        }
    }

    /// The NumPy dtype string.
    pub fn numpy_descr(self) -> &'static str {
        match self {
            ColumnKind::F32 => "<f4",
            ColumnKind::U32 => "<u4",
            ColumnKind::Bool => "|b1",
        }
    }
}

/// One stored column: name, element kind, shape and little-endian bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Column name (`obs`, `actions`, …).
    pub name: &'static str,
    /// Element type.
    pub kind: ColumnKind,
    /// Shape, `[N]` or `[N, width]`.
    pub shape: Vec<usize>,
    /// Little-endian element bytes.
    pub bytes: Vec<u8>,
}

/// Per-(checkpoint, policy kind) summary of a task's episodes, for `omrl dataset inspect`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckpointSummary {
    /// Checkpoint label.
    pub checkpoint: u32,
    /// Deterministic or stochastic episodes.
    pub deterministic: bool,
    /// Transitions.
    pub transitions: usize,
    /// Episodes.
    pub episodes: usize,
    /// Mean episode return.
    pub mean_return: f64,
    /// Lowest episode return.
    pub min_return: f64,
    /// Highest episode return.
    pub max_return: f64,
    /// Mean over the group's steps of the family's behaviour metric, when it has one
    /// ([`omrl_sim::BehaviourMetric`]: `|v − v*|` for the cheetah, forward velocity for hopper
    /// and walker).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_metric: Option<(String, f64)>,
}

impl TaskData {
    /// An empty task with the given dimensions; `sparse` decides whether dense rewards are kept.
    pub fn new(obs_dim: usize, action_dim: usize, sparse: bool) -> Self {
        Self { obs_dim, action_dim, dense_rewards: sparse.then(Vec::new), ..Default::default() }
    }

    /// Number of transitions `N`.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether the task has no transitions.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Number of episodes.
    pub fn num_episodes(&self) -> usize {
        self.episode.last().map_or(0, |&e| e as usize + 1)
    }

    /// Appends one episode collected by the checkpoint-`label` policy.
    ///
    /// # Panics
    /// If the trajectory's dimensions disagree with the task's, or its dense rewards are missing
    /// for a sparse task: the collector built it wrong.
    pub fn push_episode(&mut self, traj: &Trajectory, label: u32, deterministic: bool) {
        let t = traj.len();
        assert_eq!(traj.obs.len(), t * self.obs_dim, "trajectory obs has the wrong dimension");
        assert_eq!(traj.actions.len(), t * self.action_dim, "trajectory actions have the wrong dimension");
        let ep = self.num_episodes() as u32;
        self.obs.extend_from_slice(&traj.obs);
        self.actions.extend_from_slice(&traj.actions);
        self.rewards.extend_from_slice(&traj.rewards);
        if let Some(d) = &mut self.dense_rewards {
            assert_eq!(traj.dense_rewards.len(), t, "sparse task without dense rewards");
            d.extend_from_slice(&traj.dense_rewards);
        }
        self.next_obs.extend_from_slice(&traj.next_obs);
        self.terminated.extend_from_slice(&traj.terminated);
        self.truncated.extend_from_slice(&traj.truncated);
        self.episode.extend(std::iter::repeat_n(ep, t));
        self.checkpoint.extend(std::iter::repeat_n(label, t));
        self.deterministic.extend(std::iter::repeat_n(deterministic, t));
    }

    /// Episode returns grouped by (checkpoint, deterministic), in checkpoint order.
    pub fn summaries(&self, metric: Option<&omrl_sim::BehaviourMetric>) -> Vec<CheckpointSummary> {
        // Per (checkpoint, policy kind): transitions, episode returns, the metric's step sum.
        let mut groups: BTreeMap<(u32, bool), (usize, Vec<f64>, f64)> = BTreeMap::new();
        let mut i = 0;
        while i < self.len() {
            let ep = self.episode[i];
            let start = i;
            while i < self.len() && self.episode[i] == ep {
                i += 1;
            }
            let ret: f64 = self.rewards[start..i].iter().map(|&r| f64::from(r)).sum();
            let g = groups.entry((self.checkpoint[start], self.deterministic[start])).or_default();
            g.0 += i - start;
            g.1.push(ret);
            if let Some(m) = metric {
                let a = self.action_dim;
                g.2 += (start..i)
                    .map(|k| (m.per_step)(f64::from(self.rewards[k]), &self.actions[k * a..(k + 1) * a]))
                    .sum::<f64>();
            }
        }
        groups
            .into_iter()
            .map(|((checkpoint, deterministic), (transitions, rets, metric_sum))| CheckpointSummary {
                checkpoint,
                deterministic,
                transitions,
                episodes: rets.len(),
                mean_return: rets.iter().sum::<f64>() / rets.len() as f64,
                min_return: rets.iter().copied().fold(f64::INFINITY, f64::min),
                max_return: rets.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                mean_metric: metric.map(|m| (m.name.to_owned(), metric_sum / transitions as f64)),
            })
            .collect()
    }

    /// Every stored column with its element kind, shape and little-endian bytes, in file order.
    /// The one place the on-disk column set is defined (safetensors and `.npz` both use it).
    pub fn columns(&self) -> Vec<Column> {
        let n = self.len();
        let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let u32s = |v: &[u32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let bools = |v: &[bool]| v.iter().map(|&b| u8::from(b)).collect::<Vec<u8>>();
        let col = |name, kind, shape: Vec<usize>, bytes| Column { name, kind, shape, bytes };
        let mut cols = vec![
            col("obs", ColumnKind::F32, vec![n, self.obs_dim], f32s(&self.obs)),
            col("actions", ColumnKind::F32, vec![n, self.action_dim], f32s(&self.actions)),
            col("rewards", ColumnKind::F32, vec![n], f32s(&self.rewards)),
            col("next_obs", ColumnKind::F32, vec![n, self.obs_dim], f32s(&self.next_obs)),
            col("terminated", ColumnKind::Bool, vec![n], bools(&self.terminated)),
            col("truncated", ColumnKind::Bool, vec![n], bools(&self.truncated)),
            col("episode", ColumnKind::U32, vec![n], u32s(&self.episode)),
            col("checkpoint", ColumnKind::U32, vec![n], u32s(&self.checkpoint)),
            col("deterministic", ColumnKind::Bool, vec![n], bools(&self.deterministic)),
        ];
        if let Some(d) = &self.dense_rewards {
            cols.push(col("dense_rewards", ColumnKind::F32, vec![n], f32s(d)));
        }
        cols
    }

    /// The safetensors encoding, with `meta` in the header. Deterministic: the same data and meta
    /// give the same bytes.
    pub fn to_safetensors(&self, meta: &TaskFileMeta) -> Vec<u8> {
        let cols = self.columns();
        let views: Vec<(&str, TensorView<'_>)> = cols
            .iter()
            .map(|c| {
                let view =
                    TensorView::new(c.kind.dtype(), c.shape.clone(), &c.bytes).expect("shape matches bytes");
                (c.name, view)
            })
            .collect();
        let header = HashMap::from([("omrl".to_owned(), serde_json::to_string(meta).expect("serialisable"))]);
        safetensors::serialize(views, Some(header)).expect("in-memory serialisation cannot fail")
    }

    /// Parses and validates a task file: every column present with the right dtype and shape
    /// (`obs_dim`, `action_dim` from the manifest), dense rewards present iff `sparse`, finite
    /// values, and episode/flag consistency. Errors name `path`.
    pub fn from_safetensors(
        bytes: &[u8],
        path: &Path,
        obs_dim: usize,
        action_dim: usize,
        sparse: bool,
    ) -> Result<(Self, TaskFileMeta), StoreError> {
        let (st, meta) = parse_store_file(bytes, path)?;
        let n = st
            .tensor("rewards")
            .map_err(|_| StoreError::mismatch(path, "missing column `rewards`"))?
            .shape()
            .first()
            .copied()
            .unwrap_or(0);
        let column = |name: &str, dtype: Dtype, width: Option<usize>| -> Result<Vec<u8>, StoreError> {
            let t = st
                .tensor(name)
                .map_err(|_| StoreError::mismatch(path, format!("missing column `{name}`")))?;
            let expect_shape: Vec<usize> = match width {
                Some(w) => vec![n, w],
                None => vec![n],
            };
            if t.dtype() != dtype || t.shape() != expect_shape.as_slice() {
                return Err(StoreError::mismatch(
                    path,
                    format!(
                        "column `{name}` is {:?} {:?}, expected {dtype:?} {expect_shape:?}",
                        t.dtype(),
                        t.shape()
                    ),
                ));
            }
            Ok(t.data().to_vec())
        };
        let f32s = |name: &str, width: Option<usize>| -> Result<Vec<f32>, StoreError> {
            let v: Vec<f32> = column(name, Dtype::F32, width)?
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(StoreError::mismatch(
                    path,
                    format!("column `{name}` has a non-finite value at {i}"),
                ));
            }
            Ok(v)
        };
        let u32s = |name: &str| -> Result<Vec<u32>, StoreError> {
            Ok(column(name, Dtype::U32, None)?
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect())
        };
        let bools = |name: &str| -> Result<Vec<bool>, StoreError> {
            column(name, Dtype::BOOL, None)?
                .into_iter()
                .map(|b| match b {
                    0 => Ok(false),
                    1 => Ok(true),
                    _ => {
                        Err(StoreError::mismatch(path, format!("column `{name}` has a non-boolean byte {b}")))
                    }
                })
                .collect()
        };
        let has_dense = st.tensor("dense_rewards").is_ok();
        if has_dense != sparse {
            let why = if sparse {
                "the family is sparse but the file has no `dense_rewards`"
            } else {
                "the family is dense but the file has `dense_rewards`"
            };
            return Err(StoreError::mismatch(path, why));
        }
        let data = TaskData {
            obs_dim,
            action_dim,
            obs: f32s("obs", Some(obs_dim))?,
            actions: f32s("actions", Some(action_dim))?,
            rewards: f32s("rewards", None)?,
            dense_rewards: if sparse { Some(f32s("dense_rewards", None)?) } else { None },
            next_obs: f32s("next_obs", Some(obs_dim))?,
            terminated: bools("terminated")?,
            truncated: bools("truncated")?,
            episode: u32s("episode")?,
            checkpoint: u32s("checkpoint")?,
            deterministic: bools("deterministic")?,
        };
        data.check_episodes(path)?;
        Ok((data, meta))
    }

    /// Episodes are numbered 0, 1, … contiguously, each ends (and only ends) with a terminated or
    /// truncated row, and checkpoint/flag are constant within an episode.
    fn check_episodes(&self, path: &Path) -> Result<(), StoreError> {
        for i in 0..self.len() {
            let last = i + 1 == self.len() || self.episode[i + 1] != self.episode[i];
            let ended = self.terminated[i] || self.truncated[i];
            if last != ended {
                return Err(StoreError::mismatch(
                    path,
                    format!("row {i}: episode boundary and terminated/truncated flags disagree"),
                ));
            }
            let expect_ep = if i == 0 {
                0
            } else {
                self.episode[i - 1] + u32::from(self.episode[i] != self.episode[i - 1])
            };
            if self.episode[i] != expect_ep {
                return Err(StoreError::mismatch(
                    path,
                    format!("row {i}: episode indices are not contiguous"),
                ));
            }
            if i > 0
                && self.episode[i] == self.episode[i - 1]
                && (self.checkpoint[i] != self.checkpoint[i - 1]
                    || self.deterministic[i] != self.deterministic[i - 1])
            {
                return Err(StoreError::mismatch(
                    path,
                    format!("row {i}: checkpoint or policy flag changes mid-episode"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use omrl_sim::{Step, Trajectory};

    fn traj(len: usize, sparse: bool, offset: f64) -> Trajectory {
        let mut t = Trajectory::default();
        for k in 0..len {
            let obs = [k as f64 + offset, -(k as f64)];
            let step = Step {
                obs: vec![obs[0] + 0.1, obs[1]],
                reward: -(k as f64) - offset,
                dense_reward: sparse.then_some(-1.5),
                terminated: false,
                truncated: k + 1 == len,
            };
            t.push(&obs, &[0.5, -0.25], &step);
        }
        t
    }

    pub(crate) fn sample(sparse: bool) -> TaskData {
        let mut d = TaskData::new(2, 2, sparse);
        d.push_episode(&traj(3, sparse, 0.0), 2000, true);
        d.push_episode(&traj(3, sparse, 1.0), 2000, false);
        d.push_episode(&traj(2, sparse, 2.0), 2200, false);
        d
    }

    fn meta() -> TaskFileMeta {
        TaskFileMeta {
            schema_version: 1,
            family: "point-robot".into(),
            task: 3,
            generator_sha256: "ab".into(),
        }
    }

    #[test]
    fn round_trip_is_exact_and_deterministic() {
        for sparse in [false, true] {
            let d = sample(sparse);
            let bytes = d.to_safetensors(&meta());
            assert_eq!(bytes, d.to_safetensors(&meta()));
            let (back, m) =
                TaskData::from_safetensors(&bytes, Path::new("t.safetensors"), 2, 2, sparse).unwrap();
            assert_eq!(back, d);
            assert_eq!(m, meta());
        }
    }

    #[test]
    fn summaries_group_by_checkpoint_and_policy() {
        let s = sample(false).summaries(None);
        assert_eq!(s.len(), 3);
        assert_eq!(
            (s[0].checkpoint, s[0].deterministic, s[0].episodes, s[0].transitions),
            (2000, false, 1, 3)
        );
        assert_eq!(s[0].mean_return, -6.0);
        assert_eq!((s[1].checkpoint, s[1].deterministic), (2000, true));
        assert_eq!(s[1].mean_return, -3.0);
        assert_eq!(s[2].max_return, -5.0);
        assert_eq!(s[0].mean_metric, None);
        // Point-Robot's metric is −r per step: 3 steps returning −6 in all are 2 from the goal.
        let metric = omrl_sim::family_by_name("point-robot").unwrap().behaviour_metric();
        let s = sample(false).summaries(metric.as_ref());
        assert_eq!(s[0].mean_metric, Some(("distance to goal".to_owned(), 2.0)));
    }

    #[test]
    fn wrong_dimension_and_sparsity_are_named() {
        let bytes = sample(false).to_safetensors(&meta());
        let p = Path::new("task_03.safetensors");
        let e = TaskData::from_safetensors(&bytes, p, 3, 2, false).unwrap_err().to_string();
        assert!(e.contains("task_03.safetensors") && e.contains("`obs`"), "{e}");
        let e = TaskData::from_safetensors(&bytes, p, 2, 2, true).unwrap_err().to_string();
        assert!(e.contains("dense_rewards"), "{e}");
    }
}
