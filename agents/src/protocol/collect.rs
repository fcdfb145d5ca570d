//! Context collectors: how one evaluation run on one task gathers its context and when it
//! re-infers z (docs/protocols.md); the per-run log they return is in `record`.

use std::fmt;
use std::str::FromStr;

use omrl_sim::Env;
use rand::{Rng, RngCore};

use super::config::{ProtocolConfig, ProtocolError};
use super::record::{EpisodeLog, ExplorationRecord, TrajectoryRecord};
use crate::backbone::{BeliefFilter, MetaPolicy};
use crate::backbone::{ContextLayout, Protocol, TaskBuffer};

/// How a meta-test protocol gathers its context and when it re-infers z: the seam between the
/// test loop and each method's context strategy (docs/protocols.md §4.2–§4.4; IDAQ's collector
/// plugs in here too).
///
/// One call of [`ContextCollector::run`] is one evaluation run on one task: it starts from the
/// prior z and an empty context (§4.1 `clear_z`) on an env whose task is already set, and reports
/// trajectories until their cumulative length reaches `cfg.num_steps_per_eval`.
pub trait ContextCollector: Sync {
    /// The name used in RNG stream labels and results (`offline`, `online`, `np`, …).
    fn name(&self) -> &str;

    /// How many runs each task gets: `cfg.num_evals` repeats (docs/protocols.md §4.5), unless
    /// the collector's runs differ by what they read (the OOD-behaviour sources, §4.8).
    fn runs_per_task(&self, cfg: &ProtocolConfig) -> usize {
        cfg.num_evals
    }

    /// Runs evaluation `index` (`0..runs_per_task`) on `env`. `offline` is the task's offline
    /// buffer, for collectors that read one; every random draw (env resets, random actions,
    /// policy noise, offline sampling) comes from `rng`. Errors: an invalid `cfg`, or an env or
    /// buffer that does not fit the policy's context layout.
    fn run(
        &self,
        policy: &dyn MetaPolicy,
        env: &mut dyn Env,
        offline: Option<&TaskBuffer>,
        cfg: &ProtocolConfig,
        rng: &mut dyn RngCore,
        index: usize,
    ) -> Result<EpisodeLog, ProtocolError>;
}

/// The context and the z of one run (docs/protocols.md §4.1): starts empty with the prior. For a policy with a
/// [`BeliefFilter`] the filter's state follows the context row by row and z is always the belief
/// over the whole context (no posterior threshold, docs/methods.md §4.4).
pub(super) struct RunState<'p> {
    policy: &'p dyn MetaPolicy,
    pub(super) layout: ContextLayout,
    context: Vec<f32>,
    z: Vec<f32>,
    z_context: Option<usize>,
    belief: Option<Vec<f32>>,
}

impl<'p> RunState<'p> {
    /// Checks `cfg` and that `env` fits the policy's context layout, and starts from the prior.
    pub(super) fn new(
        policy: &'p dyn MetaPolicy,
        env: &dyn Env,
        cfg: &ProtocolConfig,
        rng: &mut dyn RngCore,
    ) -> Result<Self, ProtocolError> {
        let layout = check_run(policy, env, cfg)?;
        let belief = policy.belief_filter().map(|f| f.initial());
        Ok(Self { policy, layout, context: Vec::new(), z: policy.prior(rng), z_context: None, belief })
    }

    fn rows(&self) -> usize {
        self.context.len() / self.layout.width()
    }

    /// Appends context rows that do not come from a rollout (the offline protocol's), feeding
    /// them to the belief filter if there is one.
    pub(super) fn extend_context(&mut self, rows: &[f32]) {
        if let (Some(filter), Some(state)) = (self.policy.belief_filter(), self.belief.as_mut()) {
            for row in rows.chunks(self.layout.width()) {
                filter.update(state, row);
            }
        }
        self.context.extend_from_slice(rows);
    }

    /// `infer_posterior` on the whole accumulated context (docs/protocols.md §4.1); the filter's z for a belief.
    pub(super) fn reinfer(&mut self, rng: &mut dyn RngCore) {
        self.z = match (self.policy.belief_filter(), &self.belief) {
            (Some(filter), Some(state)) => filter.z(state),
            _ => self.policy.infer(&self.context, rng),
        };
        self.z_context = Some(self.rows());
    }

    /// The docs/protocols.md §4.1 posterior update after a reported trajectory: z is re-inferred once the
    /// `reported` transitions so far reach `num_exp_traj_eval · max_path_length`, and otherwise
    /// redrawn ([`Self::redraw`]); a belief is always current.
    fn update_after(&mut self, cfg: &ProtocolConfig, reported: usize, rng: &mut dyn RngCore) {
        if reported >= cfg.posterior_threshold() || (self.belief.is_some() && self.rows() > 0) {
            self.reinfer(rng);
        } else {
            self.redraw(rng);
        }
    }

    /// The sampler's `sample_z` after a trajectory (`resample = 1`, docs/reproducing.md):
    /// for a policy whose z is a random draw ([`MetaPolicy::samples_z`]), a fresh one from the
    /// prior while z is still the prior, else from the posterior of the rows z was inferred
    /// from. Any other policy keeps z and draws nothing.
    fn redraw(&mut self, rng: &mut dyn RngCore) {
        if !self.policy.samples_z() || self.belief.is_some() {
            return;
        }
        self.z = match self.z_context {
            None => self.policy.prior(rng),
            Some(rows) => self.policy.infer(&self.context[..rows * self.layout.width()], rng),
        };
    }

    /// The z of a trajectory that starts now: the current z, filtered step by step from the
    /// current belief for a policy with a filter.
    fn trajectory_z(&self) -> StepZ<'p> {
        StepZ { z: self.z.clone(), filter: self.policy.belief_filter().zip(self.belief.clone()) }
    }

    /// Takes the belief a trajectory that joined the context ended with.
    fn adopt(&mut self, z: StepZ<'p>) {
        if let Some((_, state)) = z.filter {
            self.belief = Some(state);
            self.z = z.z;
            self.z_context = Some(self.rows());
        }
    }

    /// One reported trajectory of the deterministic policy under the current z (docs/protocols.md §4.1), its
    /// transitions joining the context when `accumulate`, recorded with the `exploration` before it.
    pub(super) fn reported_trajectory(
        &mut self,
        env: &mut dyn Env,
        max_len: usize,
        rng: &mut dyn RngCore,
        accumulate: bool,
        exploration: Vec<ExplorationRecord>,
    ) -> TrajectoryRecord {
        let (policy, context_len, z) = (self.policy, self.rows(), self.z.clone());
        let mut step_z = self.trajectory_z();
        let sink = accumulate.then_some(&mut self.context);
        let traj = rollout(env, max_len, rng, &self.layout, sink, &mut step_z, |_, obs, z, rng| {
            policy.act(obs, z, true, rng)
        });
        if accumulate {
            self.adopt(step_z);
        }
        TrajectoryRecord {
            ret: traj.ret,
            len: traj.len,
            context_len,
            z_context: self.z_context_at_start(context_len),
            z,
            exploration,
            z_source: None,
        }
    }

    /// The `z_context` a trajectory that started with `context_len` rows ran on.
    fn z_context_at_start(&self, context_len: usize) -> Option<usize> {
        match &self.belief {
            Some(_) => (context_len > 0).then_some(context_len),
            None => self.z_context,
        }
    }
}

/// The z one trajectory acts on (docs/protocols.md §4.1): fixed, or with a [`BeliefFilter`] the belief after each
/// of the trajectory's transitions (BAMDP semantics, docs/methods.md §4.4).
pub(super) struct StepZ<'p> {
    z: Vec<f32>,
    filter: Option<(&'p dyn BeliefFilter, Vec<f32>)>,
}

impl StepZ<'_> {
    /// A z held for the whole trajectory.
    pub(super) fn fixed(z: Vec<f32>) -> Self {
        Self { z, filter: None }
    }

    /// Feeds one transition's context row to the filter, if any.
    fn observe(&mut self, row: &[f32]) {
        if let Some((filter, state)) = &mut self.filter {
            filter.update(state, row);
            self.z = filter.z(state);
        }
    }
}

/// Checks `cfg` and that `env` fits the policy's context layout (docs/protocols.md §4.1), and returns the layout.
pub(super) fn check_run(
    policy: &dyn MetaPolicy,
    env: &dyn Env,
    cfg: &ProtocolConfig,
) -> Result<ContextLayout, ProtocolError> {
    cfg.validate()?;
    let layout = policy.context_layout();
    check_width("the env's observation", layout.obs_dim, env.obs_dim())?;
    check_width("the env's action", layout.action_dim, env.action_dim())?;
    Ok(layout)
}

/// Calls `trajectory(reported transitions so far)` while the reported transitions are fewer than
/// `num_steps_per_eval` (docs/protocols.md §4.1 budget) and logs what it returns.
pub(super) fn report_until_budget(
    cfg: &ProtocolConfig,
    mut trajectory: impl FnMut(usize) -> TrajectoryRecord,
) -> EpisodeLog {
    let (mut total, mut trajectories) = (0, Vec::new());
    while total < cfg.num_steps_per_eval {
        let record = trajectory(total);
        total += record.len;
        trajectories.push(record);
    }
    EpisodeLog { trajectories }
}

pub(super) fn check_width(what: &'static str, expected: usize, found: usize) -> Result<(), ProtocolError> {
    if expected == found { Ok(()) } else { Err(ProtocolError::Dimension { what, expected, found }) }
}

/// Return and length of one trajectory.
pub(super) struct Rollout {
    /// Undiscounted return.
    pub(super) ret: f64,
    /// Transitions.
    pub(super) len: usize,
}

/// One trajectory (docs/protocols.md §4.1): `env.reset()`, then steps until `terminated || truncated` or
/// `max_len` steps, with actions from `act(t, obs, z, rng)`. Every transition becomes a context
/// row `[s, a, r(, s')]` in `layout` (raw reward, agent-space action), appended to `sink` if
/// given and fed to `z` (which changes only for a belief filter).
pub(super) fn rollout(
    env: &mut dyn Env,
    max_len: usize,
    rng: &mut dyn RngCore,
    layout: &ContextLayout,
    mut sink: Option<&mut Vec<f32>>,
    z: &mut StepZ<'_>,
    mut act: impl FnMut(usize, &[f64], &[f32], &mut dyn RngCore) -> Vec<f64>,
) -> Rollout {
    let to_f32 = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let mut obs = env.reset(rng);
    let mut out = Rollout { ret: 0.0, len: 0 };
    let mut row = Vec::with_capacity(layout.width());
    while out.len < max_len {
        let action = act(out.len, &obs, &z.z, rng);
        let step = env.step(&action);
        out.ret += step.reward;
        out.len += 1;
        if sink.is_some() || z.filter.is_some() {
            row.clear();
            layout.push_row(
                &mut row,
                &to_f32(&obs),
                &to_f32(&action),
                step.reward as f32,
                &to_f32(&step.obs),
            );
            if let Some(context) = sink.as_mut() {
                context.extend_from_slice(&row);
            }
            z.observe(&row);
        }
        obs = step.obs;
        if step.terminated || step.truncated {
            break;
        }
    }
    out
}

/// The baselines' online protocol (docs/protocols.md §4.2, `collect_online_paths`): every
/// reported trajectory runs the deterministic policy under the current z and all its transitions
/// join the context; after a trajectory, once the cumulative count reaches
/// `num_exp_traj_eval · max_path_length`, z is re-inferred from the whole context (before that,
/// a sampled z is redrawn from the prior).
#[derive(Debug, Clone, Copy, Default)]
pub struct OnlineCollector;

impl ContextCollector for OnlineCollector {
    fn name(&self) -> &str {
        "online"
    }

    fn run(
        &self,
        policy: &dyn MetaPolicy,
        env: &mut dyn Env,
        _offline: Option<&TaskBuffer>,
        cfg: &ProtocolConfig,
        rng: &mut dyn RngCore,
        _index: usize,
    ) -> Result<EpisodeLog, ProtocolError> {
        let mut st = RunState::new(policy, env, cfg, rng)?;
        Ok(report_until_budget(cfg, |total| {
            let record = st.reported_trajectory(env, cfg.max_path_length, rng, true, Vec::new());
            st.update_after(cfg, total + record.len, rng);
            record
        }))
    }
}

/// CSRO's online protocol with the non-prior strategy (docs/protocols.md §4.3,
/// `collect_np_online_paths`). Each iteration: an exploration phase of whole trajectories until
/// at least `max_path_length` transitions, all appended to the context, whose step `t` takes a
/// uniform `[−1, 1]^A` action while `(evaluation transitions so far) + t < t_r` and the
/// stochastic policy under the current z otherwise; then one deterministic evaluation
/// trajectory, reported and *not* added to the context; then z is re-inferred from the context
/// once the cumulative evaluation transitions reach `num_exp_traj_eval · max_path_length`. A
/// sampled z is redrawn after every trajectory, exploration ones included.
#[derive(Debug, Clone, Copy, Default)]
pub struct NpCollector;

impl ContextCollector for NpCollector {
    fn name(&self) -> &str {
        "np"
    }

    fn run(
        &self,
        policy: &dyn MetaPolicy,
        env: &mut dyn Env,
        _offline: Option<&TaskBuffer>,
        cfg: &ProtocolConfig,
        rng: &mut dyn RngCore,
        _index: usize,
    ) -> Result<EpisodeLog, ProtocolError> {
        let mut st = RunState::new(policy, env, cfg, rng)?;
        let (threshold, action_dim) = (cfg.random_step_threshold(), st.layout.action_dim);
        Ok(report_until_budget(cfg, |total| {
            let mut exploration = Vec::new();
            let mut explored = 0;
            while explored < cfg.max_path_length {
                let mut random_steps = 0;
                let z_context = st.z_context_at_start(st.rows());
                let mut step_z = st.trajectory_z();
                let sink = Some(&mut st.context);
                let traj = rollout(
                    env,
                    cfg.max_path_length,
                    rng,
                    &st.layout,
                    sink,
                    &mut step_z,
                    |t, obs, z, rng| {
                        if total + t < threshold {
                            random_steps += 1;
                            (0..action_dim).map(|_| rng.random_range(-1.0..1.0)).collect()
                        } else {
                            policy.act(obs, z, false, rng)
                        }
                    },
                );
                st.adopt(step_z);
                st.redraw(rng);
                explored += traj.len;
                exploration.push(ExplorationRecord { ret: traj.ret, len: traj.len, random_steps, z_context });
            }
            let record = st.reported_trajectory(env, cfg.max_path_length, rng, false, exploration);
            st.update_after(cfg, total + record.len, rng);
            record
        }))
    }
}

/// The offline-context protocol (docs/protocols.md §4.4, `collect_offline_paths`): before each
/// reported trajectory, `max_path_length` transitions drawn i.i.d. with replacement from the
/// task's offline buffer join the context and z is inferred from all of it; the deterministic
/// trajectory itself is not added.
#[derive(Debug, Clone, Copy, Default)]
pub struct OfflineCollector;

impl ContextCollector for OfflineCollector {
    fn name(&self) -> &str {
        "offline"
    }

    fn run(
        &self,
        policy: &dyn MetaPolicy,
        env: &mut dyn Env,
        offline: Option<&TaskBuffer>,
        cfg: &ProtocolConfig,
        mut rng: &mut dyn RngCore,
        _index: usize,
    ) -> Result<EpisodeLog, ProtocolError> {
        let mut st = RunState::new(policy, env, cfg, rng)?;
        let buffer = offline.ok_or(ProtocolError::MissingOffline)?;
        check_width("the offline buffer's observation", st.layout.obs_dim, buffer.obs_dim())?;
        check_width("the offline buffer's action", st.layout.action_dim, buffer.action_dim())?;
        if buffer.is_empty() {
            return Err(ProtocolError::EmptyOffline);
        }
        Ok(report_until_budget(cfg, |_| {
            let indices = offline_indices(policy, buffer, cfg.max_path_length, &mut rng);
            let mut rows = Vec::with_capacity(indices.len() * st.layout.width());
            buffer.context_rows(&indices, &st.layout, &mut rows);
            st.extend_context(&rows);
            st.reinfer(rng);
            st.reported_trajectory(env, cfg.max_path_length, rng, false, Vec::new())
        }))
    }
}

/// `n` rows of an offline buffer as a context: i.i.d. with replacement (docs/protocols.md §4.4), or for a policy
/// with a [`BeliefFilter`] consecutive rows from a trajectory start (docs/methods.md §4.4: i.i.d.
/// rows are meaningless for a recurrent belief).
pub(super) fn offline_indices(
    policy: &dyn MetaPolicy,
    buffer: &TaskBuffer,
    n: usize,
    rng: &mut impl Rng,
) -> Vec<usize> {
    if policy.belief_filter().is_some() {
        buffer.contiguous_indices(n, rng)
    } else {
        buffer.sample_indices(n, rng)
    }
}

impl Protocol {
    /// All three, in the reference's evaluation order (docs/protocols.md §4.1: online, offline, Np).
    pub const ALL: [Protocol; 3] = [Protocol::Online, Protocol::Offline, Protocol::Np];

    /// The collector that implements it.
    pub fn collector(self) -> &'static dyn ContextCollector {
        match self {
            Protocol::Offline => &OfflineCollector,
            Protocol::Online => &OnlineCollector,
            Protocol::Np => &NpCollector,
        }
    }
}

impl fmt::Display for Protocol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.collector().name())
    }
}

impl FromStr for Protocol {
    type Err = ProtocolError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Protocol::ALL
            .into_iter()
            .find(|p| p.collector().name() == s)
            .ok_or(ProtocolError::UnknownProtocol(s.into()))
    }
}
