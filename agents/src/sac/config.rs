//! SAC hyper-parameters (docs/dataset.md §2.2, pytorch_sac's `config/agent/sac.yaml`).

use serde::{Deserialize, Serialize};

use crate::nn::LogStdBound;
use crate::validate::{InvalidValue, MAX_BATCH, MAX_LAYERS, MAX_STEPS, MAX_WIDTH, Rules, f32_bytes};

/// Hyper-parameters of the SAC behaviour learner. Read from TOML profiles, so every field must be
/// given and unknown keys are rejected; [`SacConfig::paper`] holds the reference values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SacConfig {
    /// Width of every hidden layer of the actor and both critics (paper 1024).
    pub hidden_dim: usize,
    /// Number of hidden layers of each network (paper 2).
    pub hidden_depth: usize,
    /// Minibatch size of every update (paper 1024).
    pub batch_size: usize,
    /// Discount γ (paper 0.99).
    pub discount: f64,
    /// Initial temperature α₀ (paper 0.1); `log α` is learned.
    pub init_temperature: f64,
    /// Adam learning rate of the actor (paper 1e-4).
    pub actor_lr: f64,
    /// Adam learning rate of the critics (paper 1e-4).
    pub critic_lr: f64,
    /// Adam learning rate of `log α` (paper 1e-4).
    pub alpha_lr: f64,
    /// Adam `(β₁, β₂)` of all three optimisers (paper (0.9, 0.999)).
    pub adam_betas: [f64; 2],
    /// Polyak rate τ of the target critics (paper 0.005).
    pub critic_tau: f64,
    /// Soft target update every this many updates (paper 2).
    pub critic_target_update_frequency: usize,
    /// Actor and temperature update every this many updates (paper 1).
    pub actor_update_frequency: usize,
    /// `[lo, hi]` of the actor's `log σ`, reached by a tanh-affine map (paper [−5, 2]).
    pub log_std_bounds: [f64; 2],
}

/// Adam's ε: PyTorch's default, which pytorch_sac does not change (burn's default is 1e-5).
pub(crate) const ADAM_EPS: f64 = 1e-8;

impl SacConfig {
    /// The reference values (docs/dataset.md §2.2).
    pub fn paper() -> Self {
        Self {
            hidden_dim: 1024,
            hidden_depth: 2,
            batch_size: 1024,
            discount: 0.99,
            init_temperature: 0.1,
            actor_lr: 1e-4,
            critic_lr: 1e-4,
            alpha_lr: 1e-4,
            adam_betas: [0.9, 0.999],
            critic_tau: 0.005,
            critic_target_update_frequency: 2,
            actor_update_frequency: 1,
            log_std_bounds: [-5.0, 2.0],
        }
    }

    /// The paper's method on smaller networks and batches: 256-wide critics and actor, batch
    /// 256, everything else as [`SacConfig::paper`] (same learning rates, temperature, target
    /// schedule). 64× fewer matmul FLOPs per update. On Point-Robot task 0 its last checkpoint's
    /// mean stochastic return was −6.8 against the paper config's −6.4 (same seed).
    pub fn fast() -> Self {
        Self { hidden_dim: 256, batch_size: 256, ..Self::paper() }
    }

    /// A seconds-scale config for tests and CI smoke runs: 32-wide networks, batch 32.
    pub fn ci() -> Self {
        Self { hidden_dim: 32, batch_size: 32, ..Self::paper() }
    }

    /// The actor's `log σ` map.
    pub fn log_std_bound(&self) -> LogStdBound {
        LogStdBound::TanhAffine { lo: self.log_std_bounds[0], hi: self.log_std_bounds[1] }
    }

    /// Checks every value against its rule (docs/robustness.md §Configs); the error names the
    /// key (`sac.…`).
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("sac");
        r.count("hidden_dim", self.hidden_dim, MAX_WIDTH)?;
        r.count("hidden_depth", self.hidden_depth, MAX_LAYERS)?;
        r.count("batch_size", self.batch_size, MAX_BATCH)?;
        r.unit("discount", self.discount)?;
        r.positive("init_temperature", self.init_temperature)?;
        r.positive("actor_lr", self.actor_lr)?;
        r.positive("critic_lr", self.critic_lr)?;
        r.positive("alpha_lr", self.alpha_lr)?;
        r.below_one("adam_betas[0]", self.adam_betas[0])?;
        r.below_one("adam_betas[1]", self.adam_betas[1])?;
        r.unit("critic_tau", self.critic_tau)?;
        r.count("critic_target_update_frequency", self.critic_target_update_frequency, MAX_STEPS)?;
        r.count("actor_update_frequency", self.actor_update_frequency, MAX_STEPS)?;
        r.interval("log_std_bounds", self.log_std_bounds)
    }

    /// Estimated bytes of the actor, the critics and their targets with gradients and Adam's
    /// moments, and of one update's activations (docs/robustness.md §Configs).
    pub fn memory_bytes(&self, obs_dim: usize, action_dim: usize) -> u64 {
        let (h, d) = (self.hidden_dim, self.hidden_depth);
        let hidden = f32_bytes(&[h, h, d]);
        let actor = f32_bytes(&[obs_dim + 2 * action_dim + 1, h]).saturating_add(hidden);
        let critic = f32_bytes(&[obs_dim + action_dim + 1, h]).saturating_add(hidden);
        // Actor and two critics with gradients and two moments; two target critics.
        let params = actor
            .saturating_add(critic.saturating_mul(2))
            .saturating_mul(4)
            .saturating_add(critic.saturating_mul(2));
        let activations = f32_bytes(&[self.batch_size, h, d, 3, 8]);
        params.saturating_add(activations)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_a_complete_toml_table_and_rejects_unknown_keys() {
        let text = r#"
            hidden_dim = 1024
            hidden_depth = 2
            batch_size = 1024
            discount = 0.99
            init_temperature = 0.1
            actor_lr = 1e-4
            critic_lr = 1e-4
            alpha_lr = 1e-4
            adam_betas = [0.9, 0.999]
            critic_tau = 0.005
            critic_target_update_frequency = 2
            actor_update_frequency = 1
            log_std_bounds = [-5.0, 2.0]
        "#;
        let cfg: SacConfig = toml::from_str(text).unwrap();
        assert_eq!(cfg, SacConfig::paper());
        assert!(toml::from_str::<SacConfig>(&format!("{text}\nhiden_dim = 3")).is_err());
        assert!(toml::from_str::<SacConfig>("hidden_dim = 3").is_err(), "every key is required");
    }

    #[test]
    fn validation_names_the_field() {
        for cfg in [SacConfig::paper(), SacConfig::fast(), SacConfig::ci()] {
            cfg.validate().unwrap();
        }
        let bad = SacConfig { batch_size: 0, ..SacConfig::paper() };
        assert_eq!(bad.validate().unwrap_err().key, "sac.batch_size");
    }

    #[test]
    fn every_number_has_a_rule() {
        let value = toml::Value::try_from(SacConfig::paper()).unwrap();
        for (key, bad) in crate::validate::tests::mutations(&value) {
            let cfg: SacConfig = bad.try_into().unwrap();
            let e = cfg.validate().expect_err(&key);
            // `log_std_bounds` is checked as one interval.
            assert!(format!("sac.{key}").starts_with(&e.key), "{key}: {e}");
        }
    }
}
