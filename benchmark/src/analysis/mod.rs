//! Analyses of a trained run's task representations (issue 4):
//!
//! - [`shift`]: the measured context shift of every test protocol (the divergence between the z's
//!   inferred from offline contexts and from collected ones), per run and as a table over seeds.
//! - [`tsne`]: exact t-SNE (van der Maaten & Hinton 2008).
//! - [`figure`]: the t-SNE of test-task representations from Np contexts (paper Figure 8).
//!
//! [`LoadedRun`] is the run they read: its evaluation results, computed and saved where missing.

pub mod figure;
pub mod shift;
pub mod tsne;

use std::path::{Path, PathBuf};

use anyhow::Context;
use omrl_agents::backbone::EvalPolicy;
use omrl_agents::protocol::ProtocolResult;

use crate::train::{
    EVAL_DIR, RunInputs, RunSpec, TestProtocol, eval_command_seed, evaluate_protocol, load_checkpoint,
    reopen, save_eval,
};

/// The name `omrl eval` gives a result: `<protocol>-<tasks>.json` under the run's config, and
/// `<protocol>-<tasks>-b<budget>-t<random steps>-r<repeats>.json` (`ref` for a value not
/// overridden) when any of them is overridden, and `-s<seed>` after it for an evaluation seed
/// other than the run's own, so a reference-protocol result is never replaced.
pub fn eval_file_name(
    protocol: TestProtocol,
    tasks: &str,
    budget: Option<usize>,
    random_steps: Option<usize>,
    repeats: Option<usize>,
    seed: Option<u64>,
) -> String {
    let show = |v: Option<usize>| v.map_or("ref".to_owned(), |v| v.to_string());
    let variant = match (budget, random_steps, repeats) {
        (None, None, None) => String::new(),
        (b, t, r) => format!("-b{}-t{}-r{}", show(b), show(t), show(r)),
    };
    let seed = seed.map_or(String::new(), |s| format!("-s{s}"));
    format!("{protocol}-{tasks}{variant}{seed}.json")
}

/// A run directory whose data and trained policy (the latest checkpoint) are loaded on first
/// use, so that analyses of already-evaluated runs cost no loading.
pub struct LoadedRun {
    dir: PathBuf,
    spec: RunSpec,
    loaded: Option<(RunInputs, EvalPolicy)>,
}

impl LoadedRun {
    /// Opens `dir` (reads `run.json`; nothing else yet).
    pub fn open(dir: &Path) -> anyhow::Result<Self> {
        Ok(Self { dir: dir.to_path_buf(), spec: RunSpec::read(dir)?, loaded: None })
    }

    /// The run directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `run.json`.
    pub fn spec(&self) -> &RunSpec {
        &self.spec
    }

    /// The run's data (from the directory it was trained on) and the policy of its latest
    /// checkpoint. Errors: missing or changed data, no checkpoint.
    pub fn inputs_and_policy(&mut self) -> anyhow::Result<(&RunInputs, &EvalPolicy)> {
        if self.loaded.is_none() {
            let (learner, _) = load_checkpoint(&self.dir, &self.spec)?
                .with_context(|| format!("{} has no checkpoint", self.dir.display()))?;
            self.loaded = Some((reopen(&self.spec, None)?, learner.eval_policy()));
        }
        let (inputs, policy) = self.loaded.as_ref().expect("loaded just above");
        Ok((inputs, policy))
    }

    /// The test-task result of `protocol` with the run's protocol config, or with `repeats`
    /// repeats per task when given: `eval/<name>` ([`eval_file_name`]) if it exists, else
    /// evaluated with the seed `omrl eval` uses ([`eval_command_seed`]) and saved there. A file
    /// written before trajectories recorded their z is evaluated again (the same seed and
    /// checkpoint give the same returns) and replaced. Since
    /// every repeat has its own stream (docs/protocols.md §4.1), the first repeats of a result with more repeats
    /// are the runs of the one with fewer.
    pub fn test_result(
        &mut self,
        protocol: TestProtocol,
        repeats: Option<usize>,
    ) -> anyhow::Result<ProtocolResult> {
        let name = eval_file_name(protocol, "test", None, None, repeats, None);
        let file = self.dir.join(EVAL_DIR).join(&name);
        if file.is_file() {
            let text =
                crate::bounded::read_text(&file).with_context(|| format!("reading {}", file.display()))?;
            let result: ProtocolResult =
                serde_json::from_str(&text).with_context(|| format!("parsing {}", file.display()))?;
            let mut trajectories = result.tasks.iter().flat_map(|t| &t.runs).flat_map(|r| &r.trajectories);
            if trajectories.all(|t| !t.z.is_empty()) {
                return Ok(result);
            }
        }
        let mut spec = self.spec.clone();
        spec.protocol.num_evals = repeats.unwrap_or(spec.protocol.num_evals);
        spec.protocol.validate().context("the repeats asked for")?;
        let seed = eval_command_seed(&spec);
        let (inputs, policy) = self.inputs_and_policy()?;
        let result = evaluate_protocol(policy, inputs, &spec, protocol, &inputs.data.test_tasks, seed)?;
        save_eval(&self.dir, &name, &result)?;
        Ok(result)
    }
}

#[cfg(test)]
mod tests {
    use omrl_agents::protocol::Protocol;

    use super::*;

    #[test]
    fn eval_file_names_mark_overrides() {
        let np = TestProtocol::Reference(Protocol::Np);
        assert_eq!(eval_file_name(np, "test", None, None, None, None), "np-test.json");
        assert_eq!(eval_file_name(TestProtocol::Idaq, "train", None, None, None, None), "idaq-train.json");
        assert_eq!(eval_file_name(np, "test", None, None, Some(100), None), "np-test-bref-tref-r100.json");
        assert_eq!(eval_file_name(np, "test", Some(40), Some(3), None, None), "np-test-b40-t3-rref.json");
        assert_eq!(eval_file_name(np, "test", None, None, None, Some(7)), "np-test-s7.json");
    }
}
