//! What one evaluation run reports (docs/protocols.md): its trajectories, each with
//! the z it ran and where that z came from. The collectors (`collect`, `idaq`) write these
//! records and the analyses read them, so they live apart from both.

use serde::{Deserialize, Serialize};

/// One reported trajectory of a run: its return and length and what z it was conditioned on
/// (docs/protocols.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRecord {
    /// Undiscounted sum of the env's rewards (docs/protocols.md §4.1).
    #[serde(rename = "return")]
    pub ret: f64,
    /// Transitions.
    pub len: usize,
    /// Rows in the context when the trajectory started.
    pub context_len: usize,
    /// Rows of the run's context z was inferred from; `None` while z is still the prior (docs/protocols.md §4.1
    /// `clear_z`) or when it is not inferred from the run's context (IDAQ's train-task z's,
    /// docs/protocols.md §4.7).
    pub z_context: Option<usize>,
    /// The z it was conditioned on (docs/protocols.md §4.1), for the context-shift analysis and the t-SNE figure
    /// (issue 4). Empty only in result files written before it was recorded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub z: Vec<f32>,
    /// The exploration episodes collected before it (Np only, docs/protocols.md §4.3; empty otherwise).
    pub exploration: Vec<ExplorationRecord>,
    /// Where z came from (IDAQ only, docs/protocols.md §4.7; absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z_source: Option<ZSource>,
}

/// One Np exploration episode (docs/protocols.md), all of it appended to the context.
///
/// The step counter `num = init_num + t` grows with `t` while the threshold is fixed, so the
/// random steps are exactly the first `random_steps` steps and the rest are stochastic-policy
/// steps: the two counts record every step's kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExplorationRecord {
    /// Undiscounted return.
    #[serde(rename = "return")]
    pub ret: f64,
    /// Transitions.
    pub len: usize,
    /// Leading steps with a uniform `[−1, 1]^A` action.
    pub random_steps: usize,
    /// Rows the policy steps' z was inferred from; `None` for the prior.
    pub z_context: Option<usize>,
}

/// Everything one evaluation run on one task reported, in order (docs/protocols.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeLog {
    /// The reported trajectories; their lengths sum to at least `num_steps_per_eval`.
    pub trajectories: Vec<TrajectoryRecord>,
}

/// Where the z of one IDAQ trajectory came from (docs/protocols.md §4.7).
///
/// It names the value's origin, not the phase: a posterior-phase trajectory after a
/// non-improving one runs the best trajectory's belief again (docs/methods.md §5.2 step 5), which is a train
/// task's z when the best trajectory was an exploration one. The phase is the trajectory's index
/// against `IdaqCollector::exploration_trajectories`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZSource {
    /// The candidate-pool z of the train task at `index` in the train list (docs/methods.md §5.2 step 1).
    TrainTask {
        /// Position in the train list the pool was built from.
        index: usize,
    },
    /// The posterior mean from the run's context (docs/methods.md §5.2 step 2); `z_context` gives its rows.
    Posterior,
    /// z\*, the z of the 0-based logged trajectory `trajectory`, which holds the highest return
    /// so far (docs/methods.md §5.2 step 3).
    Best {
        /// Index in [`EpisodeLog::trajectories`] of the best trajectory.
        trajectory: usize,
    },
}
