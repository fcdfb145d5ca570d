//! Timing of meta-test env steps, for `omrl bench eval` and the side-by-side comparison with
//! PyTorch (docs/anchors.md §PyTorch CSRO): the online protocol (docs/protocols.md §4.2) on a
//! family's task 0 with a freshly built CSRO learner at a config's network sizes, so each step is
//! the policy's forward, the env's step and the encoder's share of the posterior updates.

use std::time::Instant;

use omrl_sim::TaskFamily;
use omrl_sim::seeding::stream;

use super::{ContextCollector, OnlineCollector, ProtocolConfig, ProtocolError};
use crate::backbone::{ContextLayout, MetaConfig, MetaLearner};
use crate::methods::csro;

/// Wall time of [`bench_eval_steps`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EvalStepBench {
    /// Env steps timed.
    pub env_steps: usize,
    /// Mean seconds per env step.
    pub per_step_s: f64,
}

/// Times `runs` online-protocol runs of CSRO's untrained policy with `cfg`'s networks on task 0
/// of `family` under `protocol`, after one untimed run; returns the time per env step.
pub fn bench_eval_steps(
    family: &dyn TaskFamily,
    cfg: &MetaConfig,
    protocol: &ProtocolConfig,
    runs: usize,
) -> Result<EvalStepBench, ProtocolError> {
    let layout = ContextLayout {
        obs_dim: family.obs_dim(),
        action_dim: family.action_dim(),
        with_next_obs: cfg.use_next_obs_in_context,
    };
    let learner = MetaLearner::new(&csro::SPEC, cfg, layout, &mut stream(0, &["bench", "eval-init"]));
    let policy = learner.eval_policy();
    let mut env = family.make_env(0);
    let mut rng = stream(0, &["bench", "eval"]);
    OnlineCollector.run(&policy, env.as_mut(), None, protocol, &mut rng, 0)?;
    let (mut steps, start) = (0, Instant::now());
    for _ in 0..runs {
        let log = OnlineCollector.run(&policy, env.as_mut(), None, protocol, &mut rng, 0)?;
        steps += log.trajectories.iter().map(|t| t.len).sum::<usize>();
    }
    Ok(EvalStepBench { env_steps: steps, per_step_s: start.elapsed().as_secs_f64() / steps.max(1) as f64 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_step_of_the_budget_is_timed() {
        let family = omrl_sim::family_by_name("point-robot").unwrap();
        let mut cfg = MetaConfig::reference("point-robot").unwrap();
        (cfg.net_size, cfg.encoder_size, cfg.hidden_layers) = (8, 8, 1);
        let protocol = ProtocolConfig::reference("point-robot").unwrap();
        let b = bench_eval_steps(family.as_ref(), &cfg, &protocol, 2).unwrap();
        assert_eq!(b.env_steps, 2 * protocol.num_steps_per_eval);
        assert!(b.per_step_s > 0.0);
    }
}
