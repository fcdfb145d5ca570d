//! IDAQ's return-based test-time context collector (docs/methods.md §5.2, `is_onlineadapt_max`), on
//! the CSRO backbone's budget (§5.3).

use omrl_sim::Env;
use omrl_sim::seeding::stream;
use rand::{Rng, RngCore};

use super::collect::{
    ContextCollector, StepZ, check_run, check_width, offline_indices, report_until_budget, rollout,
};
use super::config::{ProtocolConfig, ProtocolError};
use super::record::{EpisodeLog, TrajectoryRecord, ZSource};
use crate::backbone::MetaPolicy;
use crate::backbone::{ContextLayout, TaskBuffer};

/// IDAQ's `num_exp_traj_eval` for point and cheetah (docs/methods.md §5.1 run scripts), the default
/// of [`IdaqCollector::new`]; a family's own value is in its `FamilyReference::idaq`.
const IDAQ_EXPLORATION: usize = 10;

/// IDAQ's test-time procedure with the return-based criterion (docs/methods.md §5.2
/// `OMRLOnlineAdaptAlgorithm.collect_paths` with `is_onlineadapt_max`, `PEARLAgent`'s
/// `update_onlineadapt_max`; §5.3 for the CSRO backbone).
///
/// **Candidate pool.** [`IdaqCollector::new`] computes Z_train once per evaluation call
/// (`sample_trained_zs`): for each train buffer in order, z_i = `policy.infer` of
/// `embedding_batch_size` transitions drawn i.i.d. with replacement (contiguous for a belief filter), all from the stream
/// `stream(seed, &["eval", "idaq", "pool"])`. Build a new collector for every evaluation, since
/// the pool depends on the policy.
///
/// z is held for a whole trajectory, also for a policy with a [`super::BeliefFilter`] (whose
/// beliefs here come from [`MetaPolicy::infer`] of the contexts above, and whose pool contexts
/// are contiguous offline rows, as its offline protocol draws them).
///
/// **One run** ([`ContextCollector::run`]) starts with an empty context, no best trajectory and
/// an empty list U of used z's, and reports trajectories while fewer than `num_steps_per_eval`
/// transitions are reported. Pass k (0-based), with n = [`Self::exploration_trajectories`]:
/// 1. k < n (exploration): K = [`Self::candidates_k`] train tasks are drawn with replacement
///    (`rng.random_range(0..n_train)`, K draws, before the trajectory's reset); the one whose z
///    maximises min_{u∈U} mean_dims (z_i − u)² wins, the first on ties and so the first draw
///    while U is empty (`adapt_draw_one_task_from_prior`). The context is cleared, belief and z
///    become z_i, and z_i joins U.
/// 2. k ≥ n (posterior): at k = n the context becomes the best trajectory's updated context and
///    the belief is inferred from it (`set_onlineadapt_update_context`). Each posterior pass
///    draws K samples of the belief and runs the one farthest from U, as in step 1
///    (`adapt_draw_z_from_updated_belief`), and appends it to U. For a policy whose z is a
///    function of the context ([`MetaPolicy::samples_z`] false) the K samples all equal the
///    belief, so z = the belief and no random number is drawn.
/// 3. If reported transitions + `max_path_length` ≥ `num_steps_per_eval`, z is replaced by z\*,
///    the z of the best trajectory so far (`set_onlineadapt_z_sample`). With early termination
///    several trajectories can qualify, and each runs z\*.
/// 4. One deterministic trajectory of at most `max_path_length` steps; its score is the
///    undiscounted return of the env's reward (the return every collector reports, §4.1).
/// 5. If the score beats the best S\* (`update_onlineadapt_max`): S\* := score; the best
///    remembers the pre-trajectory context, the pre-trajectory belief and the z just used (z\*);
///    the trajectory joins the context, the belief is re-inferred from it and the result is the
///    best's updated context. Otherwise the context reverts to the best's *pre-trajectory*
///    context and the belief to the best's pre-trajectory belief.
///
/// `ProtocolConfig::num_exp_traj_eval` (the reference's posterior threshold) is not used; the
/// budget, the horizon and the config's validity are.
///
/// **Readings of the reference where §5.2 leaves room** (all literal to its code):
/// - The revert in step 5 restores the context *without* the best trajectory and the belief that
///   *produced* it, so the next posterior pass reruns the best trajectory's z (a train task's z
///   when the best was an exploration trajectory) from that shorter context; a trajectory beating
///   S\* later joins that shorter context.
/// - S\* starts below every score: the first trajectory always becomes the best. The reference
///   starts at −1e8 and would fail on a first return ≤ −1e8 or NaN (its revert restores a best
///   that does not exist); with any other first return the two agree.
/// - When the first trajectory is already the final one (`num_steps_per_eval ≤ max_path_length`)
///   there is no z\* yet and it keeps its step-1 z, where the reference would fail.
///
/// Every trajectory is logged with `z_source` ([`ZSource`]), the context rows at its start and,
/// for posterior z's, the rows they were inferred from (`z_context`; `None` for pool z's). The
/// last logged trajectory is the reported z\* one; the whole list is the per-trajectory curve.
#[derive(Debug, Clone, PartialEq)]
pub struct IdaqCollector {
    pool: Vec<Vec<f32>>,
    candidates_k: usize,
    exploration_trajectories: usize,
}

impl IdaqCollector {
    /// The candidate pool from the train tasks' offline buffers (docs/methods.md §5.2 `sample_trained_zs`, §5.3:
    /// N = CSRO's `embedding_batch_size`), with K = `candidates_k` and IDAQ's own 10 exploration
    /// trajectories (§5.1; see [`Self::with_exploration_trajectories`] and [`Self::reference`]).
    /// Draws come from `stream(seed, &["eval", "idaq", "pool"])`, the buffers in order.
    ///
    /// Errors: no train buffer, an empty one, one that does not fit the policy's context layout,
    /// `embedding_batch_size` or `candidates_k` 0.
    pub fn new(
        policy: &dyn MetaPolicy,
        train: &[&TaskBuffer],
        embedding_batch_size: usize,
        candidates_k: usize,
        seed: u64,
    ) -> Result<Self, ProtocolError> {
        if embedding_batch_size == 0 {
            return Err(ProtocolError::Config("idaq: embedding_batch_size must be at least 1".into()));
        }
        let layout = policy.context_layout();
        let mut rng = stream(seed, &["eval", "idaq", "pool"]);
        let mut pool = Vec::with_capacity(train.len());
        for (i, buffer) in train.iter().enumerate() {
            check_train_buffer(i, buffer, &layout)?;
            let mut context = Vec::with_capacity(embedding_batch_size * layout.width());
            let indices = offline_indices(policy, buffer, embedding_batch_size, &mut rng);
            buffer.context_rows(&indices, &layout, &mut context);
            pool.push(policy.infer(&context, &mut rng));
        }
        Self::from_pool(pool, candidates_k)
    }

    /// A collector on a given candidate pool Z_train (docs/methods.md §5.2), one z per train task, with K =
    /// `candidates_k` and IDAQ's 10 exploration trajectories. Errors: an empty pool, z's of
    /// different widths, `candidates_k` 0.
    pub fn from_pool(pool: Vec<Vec<f32>>, candidates_k: usize) -> Result<Self, ProtocolError> {
        let Some(first) = pool.first() else {
            return Err(ProtocolError::Config(
                "idaq: the candidate pool needs at least one train task".into(),
            ));
        };
        if let Some(i) = pool.iter().position(|z| z.len() != first.len()) {
            return Err(ProtocolError::Config(format!(
                "idaq: candidate z {i} is {} wide, but candidate z 0 is {} wide",
                pool[i].len(),
                first.len()
            )));
        }
        if candidates_k == 0 {
            return Err(ProtocolError::Config("idaq: candidates_k must be at least 1".into()));
        }
        Ok(Self { pool, candidates_k, exploration_trajectories: IDAQ_EXPLORATION })
    }

    /// [`Self::new`] with the IDAQ values the family registered as `family` states
    /// ([`omrl_sim::FamilyReference::idaq`], docs/methods.md §5.3: K = 20 and 10 exploration trajectories on
    /// Point-Robot's 400-step budget, 5 and 2 on the 600-step locomotion budget).
    pub fn reference(
        policy: &dyn MetaPolicy,
        train: &[&TaskBuffer],
        family: &str,
        embedding_batch_size: usize,
        seed: u64,
    ) -> Result<Self, ProtocolError> {
        let idaq = omrl_sim::family_by_name(family)
            .map_err(|e| ProtocolError::UnknownFamily { name: e.name, known: e.known })?
            .reference()
            .idaq;
        let collector = Self::new(policy, train, embedding_batch_size, idaq.candidates, seed)?;
        Ok(collector.with_exploration_trajectories(idaq.exploration_trajectories))
    }

    /// Sets the number of exploration trajectories (docs/methods.md §5.2 `num_exp_traj_eval`); a run rejects 0,
    /// as the posterior phase starts from the best exploration trajectory.
    pub fn with_exploration_trajectories(mut self, n: usize) -> Self {
        self.exploration_trajectories = n;
        self
    }

    /// The candidate pool Z_train, one z per train task in train-list order (docs/methods.md §5.2).
    pub fn pool(&self) -> &[Vec<f32>] {
        &self.pool
    }

    /// K, the train tasks drawn per exploration trajectory (docs/methods.md §5.2 step 1).
    pub fn candidates_k(&self) -> usize {
        self.candidates_k
    }

    /// The exploration trajectories of a run (docs/methods.md §5.2 step 1, §5.3).
    pub fn exploration_trajectories(&self) -> usize {
        self.exploration_trajectories
    }
}

/// Checks one train buffer before the pool samples it; errors name its position.
fn check_train_buffer(i: usize, buffer: &TaskBuffer, layout: &ContextLayout) -> Result<(), ProtocolError> {
    let at = |e: ProtocolError| ProtocolError::Config(format!("idaq: train buffer {i}: {e}"));
    check_width("the buffer's observation", layout.obs_dim, buffer.obs_dim()).map_err(at)?;
    check_width("the buffer's action", layout.action_dim, buffer.action_dim()).map_err(at)?;
    if buffer.is_empty() {
        return Err(at(ProtocolError::EmptyOffline));
    }
    Ok(())
}

/// The mean over dimensions of the squared difference (docs/methods.md §5.2 step 1).
fn mean_squared_distance(a: &[f32], b: &[f32]) -> f64 {
    let sum: f64 =
        a.iter().zip(b).map(|(&x, &y)| (f64::from(x) - f64::from(y)) * (f64::from(x) - f64::from(y))).sum();
    sum / a.len().max(1) as f64
}

/// docs/methods.md §5.2 steps 1 and 2 (`adapt_draw_one_task_from_prior`, `adapt_draw_z_from_updated_belief`):
/// the position of the candidate z that maximises the smallest [`mean_squared_distance`] to the
/// z's in `used`; the first wins ties, so the first candidate wins while `used` is empty.
/// `candidates` is not empty (K ≥ 1 is checked at construction).
fn farthest<'a>(candidates: impl Iterator<Item = &'a [f32]>, used: &[Vec<f32>]) -> usize {
    let spread = |z: &[f32]| used.iter().map(|u| mean_squared_distance(z, u)).fold(f64::INFINITY, f64::min);
    let mut best = (0, f64::NEG_INFINITY);
    for (i, z) in candidates.enumerate() {
        let d = spread(z);
        if i == 0 || d > best.1 {
            best = (i, d);
        }
    }
    best.0
}

/// A z, its origin, and the context it was inferred from (empty for a pool z or the prior).
#[derive(Debug, Clone)]
struct Latent {
    z: Vec<f32>,
    source: ZSource,
    context: Vec<f32>,
}

impl Latent {
    /// The context rows z was inferred from (`None` for a pool z or the prior).
    fn rows(&self, layout: &ContextLayout) -> Option<usize> {
        (!self.context.is_empty()).then(|| self.context.len() / layout.width())
    }
}

/// The best trajectory so far (docs/methods.md §5.2 step 5, the agent's `is_onlineadapt_max_*`).
struct Best {
    /// S\*.
    score: f64,
    /// Its index in the log.
    trajectory: usize,
    /// The context before it (`is_onlineadapt_max_context`).
    pre_context: Vec<f32>,
    /// The belief before it (`is_onlineadapt_max_z`).
    belief: Latent,
    /// The z it ran (`is_onlineadapt_max_z_sample`).
    z_star: Latent,
    /// The context with it appended (`is_onlineadapt_max_upd_context`).
    updated_context: Vec<f32>,
}

/// The state of one run (docs/methods.md §5.2).
struct IdaqRun<'a> {
    collector: &'a IdaqCollector,
    policy: &'a dyn MetaPolicy,
    layout: ContextLayout,
    context: Vec<f32>,
    /// The belief's mean (`z_means`); its source is never [`ZSource::Best`].
    belief: Latent,
    /// U, the z's used so far (docs/methods.md §5.2 steps 1 and 2).
    used: Vec<Vec<f32>>,
    best: Option<Best>,
}

impl IdaqRun<'_> {
    fn infer(&self, rng: &mut dyn RngCore) -> Latent {
        Latent {
            z: self.policy.infer(&self.context, rng),
            source: ZSource::Posterior,
            context: self.context.clone(),
        }
    }

    /// docs/methods.md §5.2 step 2's draw: of K samples of the belief, the one farthest from U. The belief
    /// itself when the policy does not sample z or the belief is a pool z.
    fn posterior_draw(&self, rng: &mut dyn RngCore) -> Latent {
        if !self.policy.samples_z() || self.belief.context.is_empty() {
            return self.belief.clone();
        }
        let samples: Vec<Vec<f32>> =
            (0..self.collector.candidates_k).map(|_| self.policy.infer(&self.belief.context, rng)).collect();
        let pick = farthest(samples.iter().map(Vec::as_slice), &self.used);
        Latent { z: samples[pick].clone(), ..self.belief.clone() }
    }

    /// One pass k (docs/methods.md §5.2 steps 1–5) after `reported` transitions.
    fn pass(
        &mut self,
        env: &mut dyn Env,
        cfg: &ProtocolConfig,
        k: usize,
        reported: usize,
        rng: &mut dyn RngCore,
    ) -> TrajectoryRecord {
        let c = self.collector;
        if k < c.exploration_trajectories {
            let n = c.pool.len();
            let candidates: Vec<usize> = (0..c.candidates_k).map(|_| rng.random_range(0..n)).collect();
            let index = candidates[farthest(candidates.iter().map(|&i| c.pool[i].as_slice()), &self.used)];
            self.context.clear();
            self.belief = Latent {
                z: c.pool[index].clone(),
                source: ZSource::TrainTask { index },
                context: Vec::new(),
            };
            self.used.push(c.pool[index].clone());
        } else if k == c.exploration_trajectories
            && let Some(best) = &self.best
        {
            // The first trajectory always becomes the best, so a best exists from k = 1 on.
            self.context.clone_from(&best.updated_context);
            self.belief = self.infer(rng);
        }
        let z = match &self.best {
            Some(best) if reported + cfg.max_path_length >= cfg.num_steps_per_eval => {
                Latent { source: ZSource::Best { trajectory: best.trajectory }, ..best.z_star.clone() }
            }
            _ if k >= c.exploration_trajectories => {
                let z = self.posterior_draw(rng);
                self.used.push(z.z.clone());
                z
            }
            _ => self.belief.clone(),
        };

        let (policy, pre_len) = (self.policy, self.context.len());
        let mut step_z = StepZ::fixed(z.z.clone());
        let sink = Some(&mut self.context);
        let traj =
            rollout(env, cfg.max_path_length, rng, &self.layout, sink, &mut step_z, |_, obs, z, rng| {
                policy.act(obs, z, true, rng)
            });
        let record = TrajectoryRecord {
            ret: traj.ret,
            len: traj.len,
            context_len: pre_len / self.layout.width(),
            z_context: z.rows(&self.layout),
            z: z.z.clone(),
            exploration: Vec::new(),
            z_source: Some(z.source),
        };

        if self.best.as_ref().is_none_or(|b| traj.ret > b.score) {
            let pre_context = self.context[..pre_len].to_vec();
            let inferred = self.infer(rng);
            let belief = std::mem::replace(&mut self.belief, inferred);
            let updated_context = self.context.clone();
            self.best = Some(Best {
                score: traj.ret,
                trajectory: k,
                pre_context,
                belief,
                z_star: z,
                updated_context,
            });
        } else if let Some(best) = &self.best {
            self.context.clone_from(&best.pre_context);
            self.belief = best.belief.clone();
        }
        record
    }
}

impl ContextCollector for IdaqCollector {
    fn name(&self) -> &str {
        "idaq"
    }

    /// One docs/methods.md §5.2 run (see [`IdaqCollector`]); `offline` is not read. Errors: an invalid `cfg`, an
    /// env or a pool that does not fit the policy, 0 exploration trajectories.
    fn run(
        &self,
        policy: &dyn MetaPolicy,
        env: &mut dyn Env,
        _offline: Option<&TaskBuffer>,
        cfg: &ProtocolConfig,
        rng: &mut dyn RngCore,
        _index: usize,
    ) -> Result<EpisodeLog, ProtocolError> {
        let layout = check_run(policy, env, cfg)?;
        check_width("the idaq candidate pool's z", policy.latent_dim(), self.pool[0].len())?;
        if self.exploration_trajectories == 0 {
            return Err(ProtocolError::Config(
                "idaq: exploration_trajectories must be at least 1 (the posterior phase starts from the \
                 best exploration trajectory)"
                    .into(),
            ));
        }
        // The prior, replaced by pass 0, which explores (n ≥ 1).
        let belief = Latent { z: policy.prior(rng), source: ZSource::Posterior, context: Vec::new() };
        let mut st = IdaqRun {
            collector: self,
            policy,
            layout,
            context: Vec::new(),
            belief,
            used: Vec::new(),
            best: None,
        };
        let mut k = 0;
        Ok(report_until_budget(cfg, |reported| {
            let record = st.pass(env, cfg, k, reported, rng);
            k += 1;
            record
        }))
    }
}

#[cfg(test)]
#[path = "idaq_tests.rs"]
mod tests;
