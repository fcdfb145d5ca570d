//! Settings of the meta-test protocols and their errors (docs/protocols.md §4.1, docs/configs.md §5.2).

use serde::{Deserialize, Serialize};

use crate::backbone::MetaConfig;
use crate::validate::{InvalidValue, MAX_BATCH, MAX_REPEATS, MAX_STEPS, Rules};

/// Budget, posterior-update threshold, horizon, repeats and random-exploration steps of one
/// meta-test protocol run (docs/protocols.md §4.1–§4.4, values per family in docs/configs.md §5.2).
///
/// Read from TOML or JSON: unknown keys are rejected; `num_evals` defaults to the reference's 2 and
/// `random_steps` to the reference's `0.5 · num_steps_per_eval` threshold.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolConfig {
    /// Budget: reported trajectories are collected while their cumulative transition count is
    /// below this (docs/protocols.md §4.1; 400 point, 600 most locomotion, 800 ant).
    pub num_steps_per_eval: usize,
    /// z is (re-)inferred after a reported trajectory once the cumulative reported transitions
    /// reach `num_exp_traj_eval · max_path_length` (docs/protocols.md §4.1; 1 point, 2 locomotion).
    pub num_exp_traj_eval: usize,
    /// Step limit of every trajectory and transitions drawn per offline trajectory (docs/protocols.md §4.1, §4.4).
    pub max_path_length: usize,
    /// Repeats per task, each from a fresh env and its own RNG stream (docs/protocols.md §4.1 `num_evals`).
    #[serde(default = "default_num_evals")]
    pub num_evals: usize,
    /// Np's random-step threshold t_r: an exploration step is uniformly random while
    /// `(evaluation transitions so far) + t < t_r` (docs/protocols.md §4.3). `None` means the reference's
    /// `0.5 · num_steps_per_eval`.
    #[serde(default)]
    pub random_steps: Option<usize>,
    /// Offline transitions per train task behind each z of IDAQ's candidate pool
    /// (docs/reproducing.md): CSRO's reference `embedding_batch_size` (point 1024, cheetah 100,
    /// ant 512), kept when a profile shrinks the training context. `None` means the run's own
    /// `embedding_batch_size`.
    #[serde(default)]
    pub idaq_pool_context: Option<usize>,
    /// The OOD-behaviour protocol's sources per task (docs/protocols.md §4.8): the last this many
    /// behaviour checkpoints of every task. `None` (the default) means all of them, the rule of
    /// UNICORN's reference lists.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ood_checkpoints_per_task: Option<usize>,
}

fn default_num_evals() -> usize {
    2
}

impl ProtocolConfig {
    /// The reference values for the family registered as `family`: the budget the family states
    /// ([`omrl_sim::FamilyReference::eval`]; docs/configs.md §5.2: Point-Robot variants 400 / 1 / 20, the
    /// 200-step locomotion families 600 / 2 / 200 as `num_steps_per_eval` / `num_exp_traj_eval` /
    /// `max_path_length`), two repeats, the reference's random-step threshold and IDAQ's pool
    /// context of the family's reference `embedding_batch_size`.
    pub fn reference(family: &str) -> Result<Self, ProtocolError> {
        let f = omrl_sim::family_by_name(family)
            .map_err(|e| ProtocolError::UnknownFamily { name: e.name, known: e.known })?;
        let eval = f.reference().eval;
        Ok(Self {
            num_steps_per_eval: eval.num_steps_per_eval,
            num_exp_traj_eval: eval.num_exp_traj_eval,
            max_path_length: eval.max_path_length,
            num_evals: default_num_evals(),
            random_steps: None,
            idaq_pool_context: MetaConfig::reference(family).map(|c| c.embedding_batch_size),
            ood_checkpoints_per_task: None,
        })
    }

    /// The Np random-step threshold t_r (docs/protocols.md §4.3): `random_steps` if set, else the reference's
    /// `0.5 · num_steps_per_eval`. An integer step count `n` satisfies `n < 0.5·B` exactly when
    /// `n < ⌈B / 2⌉`, so the rounding up reproduces the reference for odd budgets too.
    pub fn random_step_threshold(&self) -> usize {
        self.random_steps.unwrap_or(self.num_steps_per_eval.div_ceil(2))
    }

    /// The cumulative transition count from which z is re-inferred after a trajectory (docs/protocols.md §4.1:
    /// `num_exp_traj_eval · max_path_length`).
    pub fn posterior_threshold(&self) -> usize {
        self.num_exp_traj_eval.saturating_mul(self.max_path_length)
    }

    /// Checks every value against its rule (docs/robustness.md §Configs); the error names the
    /// key (`protocol.…`).
    pub fn validate(&self) -> Result<(), ProtocolError> {
        let r = Rules::new("protocol");
        r.count("num_steps_per_eval", self.num_steps_per_eval, MAX_STEPS)?;
        r.count_or_zero("num_exp_traj_eval", self.num_exp_traj_eval, MAX_STEPS)?;
        r.count("max_path_length", self.max_path_length, MAX_STEPS)?;
        r.count("num_evals", self.num_evals, MAX_REPEATS)?;
        if let Some(n) = self.random_steps {
            r.count_or_zero("random_steps", n, MAX_STEPS)?;
        }
        if let Some(n) = self.idaq_pool_context {
            r.count("idaq_pool_context", n, MAX_BATCH)?;
        }
        if let Some(n) = self.ood_checkpoints_per_task {
            r.count("ood_checkpoints_per_task", n, MAX_STEPS)?;
        }
        if self.posterior_threshold() > self.num_steps_per_eval {
            return Err(ProtocolError::Config(format!(
                "protocol.num_exp_traj_eval · max_path_length = {} exceeds num_steps_per_eval = {}, so the \
                 online protocols would never infer z",
                self.posterior_threshold(),
                self.num_steps_per_eval
            )));
        }
        Ok(())
    }
}

/// Why a protocol could not run (docs/protocols.md §4): a bad config, a name nobody knows, data
/// that does not fit the policy, or a task the family does not have.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    /// A config value the protocol cannot work with; the message names the field.
    #[error("{0}")]
    Config(String),
    /// A config value outside its rule (docs/robustness.md §Configs).
    #[error(transparent)]
    Invalid(#[from] InvalidValue),
    /// [`ProtocolConfig::reference`] has no values for this family.
    #[error("no reference protocol values for task family `{name}` (known: {known})")]
    UnknownFamily {
        /// The name asked for.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A protocol name other than `offline`, `online`, `np`.
    #[error("unknown protocol `{0}` (known: offline, online, np)")]
    UnknownProtocol(String),
    /// The offline protocol was given no offline buffer for the task (docs/protocols.md §4.4).
    #[error("the offline protocol needs the task's offline buffer, and none was given")]
    MissingOffline,
    /// The offline protocol was given an empty buffer, which it cannot sample from (docs/protocols.md §4.4).
    #[error("the task's offline buffer is empty")]
    EmptyOffline,
    /// The env or the offline buffer has other dimensions than the policy's context layout.
    #[error("{what} is {found} wide, but the policy's context layout expects {expected}")]
    Dimension {
        /// Which width disagrees, e.g. "the env's observation".
        what: &'static str,
        /// The policy's width.
        expected: usize,
        /// The env's or buffer's width.
        found: usize,
    },
    /// A task index the family does not have.
    #[error("task {task} is out of range (the family has {num_tasks} tasks)")]
    TaskOutOfRange {
        /// The index asked for.
        task: usize,
        /// The family's task count.
        num_tasks: usize,
    },
    /// A run of one task and repeat failed.
    #[error("task {task}, repeat {repeat}: {source}")]
    Run {
        /// The task index.
        task: usize,
        /// The repeat index.
        repeat: usize,
        /// What went wrong.
        source: Box<ProtocolError>,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_values_per_family() {
        let point = ProtocolConfig::reference("point-robot").unwrap();
        assert_eq!((point.num_steps_per_eval, point.num_exp_traj_eval, point.max_path_length), (400, 1, 20));
        assert_eq!(
            (point.num_evals, point.random_step_threshold(), point.posterior_threshold()),
            (2, 200, 20)
        );
        assert_eq!(ProtocolConfig::reference("sparse-point-robot-idaq-b").unwrap(), point);
        assert_eq!(point.idaq_pool_context, Some(1024));
        let cheetah = ProtocolConfig::reference("cheetah-vel").unwrap();
        assert_eq!(
            (cheetah.num_steps_per_eval, cheetah.num_exp_traj_eval, cheetah.max_path_length),
            (600, 2, 200)
        );
        assert_eq!((cheetah.random_step_threshold(), cheetah.posterior_threshold()), (300, 400));
        assert_eq!(cheetah.idaq_pool_context, Some(100));
        let walker = ProtocolConfig::reference("walker-rand-params").unwrap();
        assert_eq!(
            ProtocolConfig { idaq_pool_context: cheetah.idaq_pool_context, ..walker.clone() },
            cheetah
        );
        assert_eq!(walker.idaq_pool_context, Some(256));
        for f in omrl_sim::families() {
            ProtocolConfig::reference(f.name()).unwrap().validate().unwrap();
        }
        let e = ProtocolConfig::reference("point-robbot").unwrap_err().to_string();
        assert!(e.contains("point-robbot") && e.contains("walker-rand-params"), "{e}");
    }

    #[test]
    fn odd_budgets_round_the_threshold_up_and_random_steps_overrides_it() {
        let odd =
            ProtocolConfig { num_steps_per_eval: 601, ..ProtocolConfig::reference("cheetah-vel").unwrap() };
        assert_eq!(odd.random_step_threshold(), 301);
        let set = ProtocolConfig { random_steps: Some(50), ..odd };
        assert_eq!(set.random_step_threshold(), 50);
    }

    #[test]
    fn reads_toml_with_defaults_and_rejects_unknown_keys() {
        let text = "num_steps_per_eval = 400\nnum_exp_traj_eval = 1\nmax_path_length = 20";
        let cfg: ProtocolConfig = toml::from_str(text).unwrap();
        let pool_from_the_run =
            ProtocolConfig { idaq_pool_context: None, ..ProtocolConfig::reference("point-robot").unwrap() };
        assert_eq!(cfg, pool_from_the_run);
        let with_tr: ProtocolConfig = toml::from_str(&format!("{text}\nrandom_steps = 100")).unwrap();
        assert_eq!(with_tr.random_step_threshold(), 100);
        assert!(toml::from_str::<ProtocolConfig>(&format!("{text}\nnum_eval = 3")).is_err());
        assert!(toml::from_str::<ProtocolConfig>("num_steps_per_eval = 400").is_err());
    }

    #[test]
    fn validation_names_the_field() {
        let ok = ProtocolConfig::reference("point-robot").unwrap();
        for (bad, field) in [
            (ProtocolConfig { num_steps_per_eval: 0, ..ok.clone() }, "num_steps_per_eval"),
            (ProtocolConfig { max_path_length: 0, ..ok.clone() }, "max_path_length"),
            (ProtocolConfig { num_evals: 0, ..ok.clone() }, "num_evals"),
            (ProtocolConfig { idaq_pool_context: Some(0), ..ok.clone() }, "idaq_pool_context"),
            (ProtocolConfig { ood_checkpoints_per_task: Some(0), ..ok.clone() }, "ood_checkpoints_per_task"),
            (ProtocolConfig { num_exp_traj_eval: 21, ..ok.clone() }, "num_exp_traj_eval"),
        ] {
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
    }

    #[test]
    fn every_number_has_a_rule() {
        let cfg = ProtocolConfig {
            random_steps: Some(3),
            ood_checkpoints_per_task: Some(2),
            ..ProtocolConfig::reference("point-robot").unwrap()
        };
        let value = toml::Value::try_from(&cfg).unwrap();
        for (key, bad) in crate::validate::tests::mutations(&value) {
            let c: ProtocolConfig = bad.try_into().unwrap();
            let e = c.validate().expect_err(&key).to_string();
            assert!(e.contains(&key), "{key}: {e}");
        }
    }
}
