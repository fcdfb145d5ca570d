//! The OOD-behaviour context protocol (docs/protocols.md §4.8): contexts gathered on the test task
//! by behaviour policies other than the one that made the task's data.

use omrl_sim::Env;
use rand::RngCore;

use super::collect::{ContextCollector, RunState, StepZ, check_width, rollout};
use super::config::{ProtocolConfig, ProtocolError};
use super::record::EpisodeLog;
use crate::backbone::{MetaPolicy, TaskBuffer};
use crate::sac::BehaviourActor;

/// One behaviour policy a context can come from: a stored checkpoint of some task's SAC learner.
#[derive(Debug)]
pub struct ContextSource {
    /// Where it comes from, for results (`task 3 @ 2200`: the task whose data it made, and the
    /// checkpoint label).
    pub name: String,
    /// The frozen actor.
    pub actor: BehaviourActor,
}

/// UNICORN's OOD test (docs/protocols.md §4.8): run `k` on a test task takes its context from
/// source `k`, as one stochastic episode of that behaviour policy on the test task; z is inferred
/// once from it (a belief filter reads it row by row), and one deterministic trajectory under that
/// z is reported. A task's result is the mean over the sources, so the protocol's average is the
/// mean over (task, source) pairs: the reference's mean over checkpoints of the mean over tasks.
#[derive(Debug)]
pub struct OodBehaviourCollector {
    sources: Vec<ContextSource>,
}

impl OodBehaviourCollector {
    /// The collector over `sources`, in the order their runs are reported. Errors: no source.
    pub fn new(sources: Vec<ContextSource>) -> Result<Self, ProtocolError> {
        if sources.is_empty() {
            return Err(ProtocolError::Config(
                "the ood-behaviour protocol needs at least one context source".into(),
            ));
        }
        Ok(Self { sources })
    }

    /// The sources, in run order.
    pub fn sources(&self) -> &[ContextSource] {
        &self.sources
    }
}

impl ContextCollector for OodBehaviourCollector {
    fn name(&self) -> &str {
        "ood-behaviour"
    }

    fn runs_per_task(&self, _cfg: &ProtocolConfig) -> usize {
        self.sources.len()
    }

    fn run(
        &self,
        policy: &dyn MetaPolicy,
        env: &mut dyn Env,
        _offline: Option<&TaskBuffer>,
        cfg: &ProtocolConfig,
        rng: &mut dyn RngCore,
        index: usize,
    ) -> Result<EpisodeLog, ProtocolError> {
        let mut st = RunState::new(policy, env, cfg, rng)?;
        let source = self.sources.get(index).ok_or_else(|| {
            ProtocolError::Config(format!("run {index} asked of {} context sources", self.sources.len()))
        })?;
        check_width("the behaviour policy's observation", st.layout.obs_dim, source.actor.obs_dim())?;
        check_width("the behaviour policy's action", st.layout.action_dim, source.actor.action_dim())?;
        let mut rows = Vec::new();
        let mut held = StepZ::fixed(Vec::new());
        rollout(env, cfg.max_path_length, rng, &st.layout, Some(&mut rows), &mut held, |_, obs, _, rng| {
            source.actor.act(obs, false, rng)
        });
        st.extend_context(&rows);
        st.reinfer(rng);
        Ok(EpisodeLog {
            trajectories: vec![st.reported_trajectory(env, cfg.max_path_length, rng, false, Vec::new())],
        })
    }
}
