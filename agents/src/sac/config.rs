//! SAC hyper-parameters (reference-csro.md §2.2, pytorch_sac's `config/agent/sac.yaml`).

use serde::{Deserialize, Serialize};

use crate::nn::LogStdBound;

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
    /// The reference values (reference-csro.md §2.2).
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

    /// Checks the values a run cannot work with; returns a description of the first problem.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("hidden_dim", self.hidden_dim),
            ("hidden_depth", self.hidden_depth),
            ("batch_size", self.batch_size),
            ("critic_target_update_frequency", self.critic_target_update_frequency),
            ("actor_update_frequency", self.actor_update_frequency),
        ];
        if let Some((name, _)) = positive.iter().find(|(_, v)| *v == 0) {
            return Err(format!("sac.{name} must be at least 1"));
        }
        if !(0.0..=1.0).contains(&self.critic_tau) || !(0.0..=1.0).contains(&self.discount) {
            return Err("sac.critic_tau and sac.discount must lie in [0, 1]".into());
        }
        if self.init_temperature <= 0.0 {
            return Err("sac.init_temperature must be positive".into());
        }
        if self.log_std_bounds[0] >= self.log_std_bounds[1] {
            return Err("sac.log_std_bounds must be [lo, hi] with lo < hi".into());
        }
        Ok(())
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
        assert!(bad.validate().unwrap_err().contains("batch_size"));
    }
}
