//! The test protocols `omrl eval` and `omrl reproduce` score a run under (docs/protocols.md §4):
//! the reference's three, IDAQ's collection and UNICORN's OOD-behaviour contexts, the last built
//! from the store's behaviour-policy files.

use anyhow::Context;
use omrl_agents::backbone::TaskBuffer;
use omrl_agents::protocol::{
    ContextSource, IdaqCollector, MetaPolicy, OodBehaviourCollector, Protocol, ProtocolConfig,
    ProtocolResult, evaluate,
};
use omrl_agents::sac::{BehaviourActor, BehaviourConfig};

use super::inputs::RunInputs;
use super::spec::RunSpec;
use crate::store::{Store, policy_file_name};

/// A test protocol `omrl eval` can run: the reference's three (docs/protocols.md §4.2–§4.4), IDAQ's
/// return-based collection (docs/methods.md §5.2), whose candidate pool comes from the train tasks,
/// or contexts from other behaviour policies (docs/protocols.md §4.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TestProtocol {
    /// One of the reference's protocols.
    Reference(Protocol),
    /// IDAQ's collector with the docs/methods.md §5.3 values for the family.
    Idaq,
    /// UNICORN's OOD test: one stochastic episode of a stored behaviour checkpoint as the context.
    OodBehaviour,
}

impl TestProtocol {
    /// Every test protocol, in the order `omrl eval --help` lists them.
    pub const ALL: [TestProtocol; 5] = [
        TestProtocol::Reference(Protocol::Online),
        TestProtocol::Reference(Protocol::Offline),
        TestProtocol::Reference(Protocol::Np),
        TestProtocol::Idaq,
        TestProtocol::OodBehaviour,
    ];
}

impl std::str::FromStr for TestProtocol {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> anyhow::Result<Self> {
        Self::ALL.into_iter().find(|p| p.to_string() == s).ok_or_else(|| {
            let known: Vec<String> = Self::ALL.iter().map(ToString::to_string).collect();
            anyhow::anyhow!("unknown protocol `{s}` (known: {})", known.join(", "))
        })
    }
}

impl std::fmt::Display for TestProtocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Reference(p) => write!(f, "{p}"),
            Self::Idaq => f.write_str("idaq"),
            Self::OodBehaviour => f.write_str("ood-behaviour"),
        }
    }
}

/// Runs `protocol` on `tasks` of the run's family with `policy`.
pub fn evaluate_protocol(
    policy: &dyn MetaPolicy,
    inputs: &RunInputs,
    spec: &RunSpec,
    protocol: TestProtocol,
    tasks: &[usize],
    seed: u64,
) -> anyhow::Result<ProtocolResult> {
    let train_index: std::collections::BTreeMap<usize, &TaskBuffer> =
        inputs.data.train_tasks.iter().copied().zip(&inputs.data.train).collect();
    let lookup = |task: usize| inputs.data.test.get(&task).or_else(|| train_index.get(&task).copied());
    let family = inputs.family.as_ref();
    let result = match protocol {
        TestProtocol::Reference(p) => {
            evaluate(policy, family, tasks, p.collector(), &lookup, &spec.protocol, seed)?
        }
        TestProtocol::Idaq => {
            let train: Vec<&TaskBuffer> = inputs.data.train.iter().collect();
            let n = spec.protocol.idaq_pool_context.unwrap_or(spec.config.embedding_batch_size);
            let idaq = IdaqCollector::reference(policy, &train, family.name(), n, seed)?;
            evaluate(policy, family, tasks, &idaq, &lookup, &spec.protocol, seed)?
        }
        TestProtocol::OodBehaviour => {
            let ood = OodBehaviourCollector::new(ood_sources(&inputs.store, &spec.protocol)?)?;
            let mut result = evaluate(policy, family, tasks, &ood, &lookup, &spec.protocol, seed)?;
            result.context_sources = ood.sources().iter().map(|s| s.name.clone()).collect();
            result
        }
    };
    Ok(result)
}

/// The OOD-behaviour protocol's sources (docs/protocols.md §4.8): the stored actor of every
/// checkpoint of every task of `store`, by task then label, or the last
/// `cfg.ood_checkpoints_per_task` of each task. Errors: a store without policy files (schema 1),
/// or one whose files do not verify, naming the file.
pub fn ood_sources(store: &Store, cfg: &ProtocolConfig) -> anyhow::Result<Vec<ContextSource>> {
    let m = store.manifest();
    let behaviour: BehaviourConfig =
        serde_json::from_value(m.generator.config.clone()).with_context(|| {
            format!("{}: field `generator.config` is not a behaviour config", store.dir().display())
        })?;
    let mut sources = Vec::new();
    for task in store.tasks() {
        let policies = store.load_policies(task)?;
        let keep = cfg.ood_checkpoints_per_task.unwrap_or(policies.len()).min(policies.len());
        for p in &policies[policies.len() - keep..] {
            let actor =
                BehaviourActor::new(&behaviour.sac, m.obs_dim, m.action_dim, &p.layers).map_err(|e| {
                    let file = store.dir().join(policy_file_name(task));
                    anyhow::anyhow!("{}: checkpoint {}: {e}", file.display(), p.label)
                })?;
            sources.push(ContextSource { name: format!("task {task} @ {}", p.label), actor });
        }
    }
    Ok(sources)
}
