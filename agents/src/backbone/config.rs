//! Hyper-parameters of offline meta-training on the common backbone (docs/backbone.md §3.4,
//! §3.5, docs/configs.md §5.1, §5.2), with the paper-vs-code options of docs/paper-vs-code.md §6.6–6.10.

use serde::{Deserialize, Serialize};

use crate::validate::{
    InvalidValue, MAX_BATCH, MAX_LAYERS, MAX_STEPS, MAX_WIDTH, Rules, f32_bytes, fits_in_memory,
};

/// The method sections of a [`MetaConfig`], by name; a section may be partial (only the keys a
/// family or profile set) until [`MetaConfig::keep_sections`] completes it. Values are tables;
/// anything else is a key the backbone does not have, which [`MetaConfig::validate`] refuses.
pub type Sections = std::collections::BTreeMap<String, toml::Value>;

/// [`Sections`] from any format, JSON's `null` (an unset optional value, which TOML has no
/// word for: older `run.json` files hold `"subsample_elbos": null`) read as the key being absent.
/// Every other value, NaN included, is kept for validation to judge.
fn sections_without_nulls<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Sections, D::Error> {
    use serde::de::{MapAccess, SeqAccess, Visitor};

    /// A value, or `None` for null.
    struct Nullable(Option<toml::Value>);

    impl<'de> Deserialize<'de> for Nullable {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = Nullable;
                fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                    f.write_str("a config value")
                }
                fn visit_bool<E>(self, v: bool) -> Result<Nullable, E> {
                    Ok(Nullable(Some(toml::Value::Boolean(v))))
                }
                fn visit_i64<E>(self, v: i64) -> Result<Nullable, E> {
                    Ok(Nullable(Some(toml::Value::Integer(v))))
                }
                fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Nullable, E> {
                    let v = i64::try_from(v).map_err(|_| E::custom(format!("{v} is too large")))?;
                    Ok(Nullable(Some(toml::Value::Integer(v))))
                }
                fn visit_f64<E>(self, v: f64) -> Result<Nullable, E> {
                    Ok(Nullable(Some(toml::Value::Float(v))))
                }
                fn visit_str<E>(self, v: &str) -> Result<Nullable, E> {
                    Ok(Nullable(Some(toml::Value::String(v.to_owned()))))
                }
                fn visit_unit<E>(self) -> Result<Nullable, E> {
                    Ok(Nullable(None))
                }
                fn visit_none<E>(self) -> Result<Nullable, E> {
                    Ok(Nullable(None))
                }
                fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<Nullable, A::Error> {
                    let mut out = Vec::new();
                    while let Some(Nullable(v)) = a.next_element()? {
                        out.extend(v);
                    }
                    Ok(Nullable(Some(toml::Value::Array(out))))
                }
                fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<Nullable, A::Error> {
                    let mut out = toml::Table::new();
                    while let Some((k, Nullable(v))) = a.next_entry::<String, Nullable>()? {
                        if let Some(v) = v {
                            out.insert(k, v);
                        }
                    }
                    Ok(Nullable(Some(toml::Value::Table(out))))
                }
            }
            d.deserialize_any(V)
        }
    }

    let raw = std::collections::BTreeMap::<String, Nullable>::deserialize(d)?;
    Ok(raw.into_iter().filter_map(|(k, Nullable(v))| Some((k, v?))).collect())
}

/// The BRAC behaviour-regularisation part of the backbone (docs/backbone.md §3.3 steps 4, 5,
/// 14, 15; docs/paper-vs-code.md §6.11–6.14).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BracConfig {
    /// Regularise the policy by `α·D̂_KL` (`use_brac`; off for Point-Robot). When off, omrl skips
    /// the dual critic and α work entirely; the reference computes them every step and throws
    /// them away (docs/paper-vs-code.md §6.12), which changes no result.
    pub use_brac: bool,
    /// Dual-critic Adam steps per training step (`c_iter`, 3); the 2nd and later each use a
    /// freshly sampled SAC batch.
    pub c_iter: usize,
    /// Adam learning rate of the dual critic (`c_lr`, 1e-4).
    pub c_lr: f64,
    /// Weight of the dual critic's output-magnitude penalty (the reference's "gradient
    /// penalty", docs/paper-vs-code.md §6.11; 5).
    pub penalty_weight: f64,
    /// Initial raw α (`alpha_init`: 50 cheetah/hopper/walker, 500 ant/humanoid).
    pub alpha_init: f64,
    /// Upper clip of α when read (`alpha_max`: 2000, 1e4 hopper/walker).
    pub alpha_max: f64,
    /// SGD learning rate of the raw α (`alpha_lr`, 1).
    pub alpha_lr: f64,
    /// Divergence the α update aims at (`target_divergence`, 0.05).
    pub target_divergence: f64,
}

impl BracConfig {
    /// Checks the section's values (`brac.…`). `c_iter` may be 0 only with `use_brac` off.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("brac");
        if self.use_brac {
            r.count("c_iter", self.c_iter, MAX_STEPS)?;
        } else {
            r.count_or_zero("c_iter", self.c_iter, MAX_STEPS)?;
        }
        r.positive("c_lr", self.c_lr)?;
        r.non_negative("penalty_weight", self.penalty_weight)?;
        r.non_negative("alpha_init", self.alpha_init)?;
        r.non_negative("alpha_max", self.alpha_max)?;
        r.positive("alpha_lr", self.alpha_lr)?;
        r.finite("target_divergence", self.target_divergence)
    }
}

/// Which reward the critic learns from on a sparse family (docs/methods.md §7 `critic_reward`);
/// contexts and reported returns always use the sparse one. Dense families have one reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CriticReward {
    /// The dense `−distance` (FOCAL's `sample_sac`, IDAQ unless `is_true_sparse_rewards`).
    #[default]
    Dense,
    /// The sparse reward the env reports.
    Sparse,
}

/// Everything that defines offline meta-training on one family (docs/backbone.md §3, docs/configs.md §5).
///
/// Read from TOML profiles as overrides of [`MetaConfig::reference`]. A key that is neither the
/// backbone's nor a table is refused by [`MetaConfig::validate`], which checks ranges; a table is a
/// method's section, checked by [`MetaConfig::validate_sections`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetaConfig {
    /// Tasks per meta-batch T (`meta_batch`: 16, ant 10), drawn without replacement.
    pub meta_batch: usize,
    /// SAC transitions per task B (`batch_size`, 256).
    pub batch_size: usize,
    /// Context transitions per task N (`embedding_batch_size`: point 1024, cheetah 100, ant 512,
    /// others 256).
    pub embedding_batch_size: usize,
    /// Context rows are `[s, a, r, s']` instead of `[s, a, r]` (`use_next_obs_in_context`: true
    /// for hopper and walker only; the paper's Figure 2 always uses s', docs/paper-vs-code.md §6.6).
    pub use_next_obs_in_context: bool,
    /// Mark the last stored row of every episode terminal, time-limit ends included, as the
    /// reference's loader does (docs/dataset.md §2.5, docs/paper-vs-code.md §6.16); `false` marks only true terminations.
    pub terminal_on_timeout: bool,
    /// The critic's reward on sparse families (ignored on dense ones).
    #[serde(default)]
    pub critic_reward: CriticReward,
    /// Checkpoint labels the training data is drawn from, as Python's `range(start, stop, step)`
    /// (`train_epoch` / `eval_epoch`, docs/dataset.md §2.5). Only stochastic episodes are used (`sample = 1`).
    pub checkpoints: [u32; 3],
    /// Episodes used per checkpoint (`n_trj`, 50), the first ones stored.
    pub episodes_per_checkpoint: usize,
    /// Width L of z (`latent_size`: 20, walker 40).
    pub latent_size: usize,
    /// Hidden width of Q1, Q2, V, V̄, the policy and the dual critic (`net_size`, 256).
    pub net_size: usize,
    /// Hidden width of the encoder and q_ψ (200).
    pub encoder_size: usize,
    /// Hidden layers of every network (3).
    pub hidden_layers: usize,
    /// Discount γ (0.99, point 0.9).
    pub discount: f64,
    /// Reward scale ρ in the Q target (5, point 100); the entropy temperature is 1.
    pub reward_scale: f64,
    /// Polyak rate of the target V (`soft_target_tau`, 0.005).
    pub soft_target_tau: f64,
    /// Adam learning rate of the policy (3e-4).
    pub policy_lr: f64,
    /// Adam learning rate of Q1 and Q2 (3e-4).
    pub qf_lr: f64,
    /// Adam learning rate of V (3e-4).
    pub vf_lr: f64,
    /// Adam learning rate of the encoder and q_ψ (`context_lr`, 3e-4).
    pub context_lr: f64,
    /// Weight of `mean(μ²)` in the policy loss (1e-3).
    pub policy_mean_reg_weight: f64,
    /// Weight of `mean(log σ²)` in the policy loss (1e-3).
    pub policy_std_reg_weight: f64,
    /// Subtract `log π` in the V target and add it to the policy loss (`max_entropy`, true).
    pub max_entropy: bool,
    /// Feed the un-detached z to Q1 and Q2 so the Bellman error trains the encoder
    /// (`allow_backward_z`, false; docs/backbone.md §3.3 step 3).
    pub allow_backward_z: bool,
    /// Behaviour regularisation.
    pub brac: BracConfig,
    /// The method sections (`csro`, `corro`, …) by name, each owned by its method
    /// ([`super::MethodConfig`]); a run keeps only the ones its method reads.
    #[serde(flatten, deserialize_with = "sections_without_nulls")]
    pub sections: Sections,
    /// Outer-loop iterations (`num_iterations`: point 65, others 105).
    pub num_iterations: usize,
    /// Training steps per iteration (`num_train_steps_per_itr`: 1000, ant 2000).
    pub num_train_steps_per_itr: usize,
}

/// `overrides` applied onto `value` key by key, recursing into tables: how a family's reference
/// overrides and a profile's `[train.*]` tables change a config.
pub fn merge_toml(value: &mut toml::Table, overrides: &toml::Table) {
    for (key, v) in overrides {
        match (value.get_mut(key), v) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(o)) => merge_toml(inner, o),
            _ => {
                value.insert(key.clone(), v.clone());
            }
        }
    }
}

/// The MuJoCo-family defaults of `configs/default.py`, onto which [`MetaConfig::reference`]
/// applies each family's own values.
fn mujoco_default() -> MetaConfig {
    MetaConfig {
        meta_batch: 16,
        batch_size: 256,
        embedding_batch_size: 256,
        use_next_obs_in_context: false,
        terminal_on_timeout: true,
        critic_reward: CriticReward::Dense,
        checkpoints: [50_000, 1_000_000, 50_000],
        episodes_per_checkpoint: 50,
        latent_size: 20,
        net_size: 256,
        encoder_size: 200,
        hidden_layers: 3,
        discount: 0.99,
        reward_scale: 5.0,
        soft_target_tau: 0.005,
        policy_lr: 3e-4,
        qf_lr: 3e-4,
        vf_lr: 3e-4,
        context_lr: 3e-4,
        policy_mean_reg_weight: 1e-3,
        policy_std_reg_weight: 1e-3,
        max_entropy: true,
        allow_backward_z: false,
        brac: BracConfig {
            use_brac: true,
            c_iter: 3,
            c_lr: 1e-4,
            penalty_weight: 5.0,
            alpha_init: 500.0,
            alpha_max: 2000.0,
            alpha_lr: 1.0,
            target_divergence: 0.05,
        },
        sections: Sections::new(),
        num_iterations: 105,
        num_train_steps_per_itr: 1000,
    }
}

impl MetaConfig {
    /// The reference CSRO configuration of the family registered as `family`: the MuJoCo defaults
    /// with the overrides the family states next to its env
    /// ([`omrl_sim::FamilyReference::meta_overrides`], the authors' `configs/<env>.json`), or
    /// `None` for a name the registry does not have.
    ///
    /// # Panics
    /// If a family's stated overrides do not parse as a config (compiled-in data, tested for
    /// every registered family).
    pub fn reference(family: &str) -> Option<Self> {
        let f = omrl_sim::family_by_name(family).ok()?;
        let mut value = toml::Table::try_from(mujoco_default()).expect("the defaults serialise");
        for text in f.reference().meta_overrides {
            let overrides: toml::Table =
                text.parse().unwrap_or_else(|e| panic!("{family}'s reference overrides: {e}"));
            merge_toml(&mut value, &overrides);
        }
        let mut c: MetaConfig =
            value.try_into().unwrap_or_else(|e| panic!("{family}'s reference overrides: {e}"));
        // A family with fewer train tasks than the meta-batch (IDAQ setting B keeps 15 of the 16)
        // trains on all of them every step. omrl's decision: still distinct tasks
        // (`mb_replace = False`, no DML positives, as in CSRO and IDAQ's `CPEARL`), rather than
        // a meta-batch drawn with replacement.
        c.meta_batch = c.meta_batch.min(f.split().train.len());
        Some(c)
    }

    /// Checks every value against its rule (docs/robustness.md §Configs); the error names the
    /// dotted key (`corro.temperature`, `brac.c_lr`, …).
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("");
        r.count("meta_batch", self.meta_batch, MAX_BATCH)?;
        r.count("batch_size", self.batch_size, MAX_BATCH)?;
        r.count("embedding_batch_size", self.embedding_batch_size, MAX_BATCH)?;
        let [start, stop, step] = self.checkpoints;
        if step == 0 || start >= stop {
            return Err(r.invalid(
                "checkpoints",
                format!("{:?}", self.checkpoints),
                "must be a non-empty range(start, stop, step)",
            ));
        }
        r.count("episodes_per_checkpoint", self.episodes_per_checkpoint, MAX_STEPS)?;
        r.count("latent_size", self.latent_size, MAX_WIDTH)?;
        r.count("net_size", self.net_size, MAX_WIDTH)?;
        r.count("encoder_size", self.encoder_size, MAX_WIDTH)?;
        r.count("hidden_layers", self.hidden_layers, MAX_LAYERS)?;
        r.unit("discount", self.discount)?;
        r.positive("reward_scale", self.reward_scale)?;
        r.unit("soft_target_tau", self.soft_target_tau)?;
        for (key, lr) in [
            ("policy_lr", self.policy_lr),
            ("qf_lr", self.qf_lr),
            ("vf_lr", self.vf_lr),
            ("context_lr", self.context_lr),
        ] {
            r.positive(key, lr)?;
        }
        r.non_negative("policy_mean_reg_weight", self.policy_mean_reg_weight)?;
        r.non_negative("policy_std_reg_weight", self.policy_std_reg_weight)?;
        self.brac.validate()?;
        for (name, value) in &self.sections {
            if !value.is_table() {
                return Err(r.invalid(name, value, "is not a key of the backbone's config"));
            }
        }
        r.count("num_iterations", self.num_iterations, MAX_STEPS)?;
        r.count("num_train_steps_per_itr", self.num_train_steps_per_itr, MAX_STEPS)
    }

    /// Estimated bytes of one training step on data with `obs_dim`/`action_dim`: the backbone's
    /// five networks and the two encoder-side ones with gradients and Adam's moments, and the
    /// activations of the meta-batch's SAC batches and contexts (docs/robustness.md §Configs).
    pub fn memory_bytes(&self, obs_dim: usize, action_dim: usize) -> u64 {
        let (h, e, d) = (self.net_size, self.encoder_size, self.hidden_layers);
        let input = 2 * obs_dim + action_dim + 1 + self.latent_size;
        let backbone = f32_bytes(&[h, h, d]).saturating_add(f32_bytes(&[input, h])).saturating_mul(6);
        let encoders = f32_bytes(&[e, e, d]).saturating_add(f32_bytes(&[input, e])).saturating_mul(2);
        let params = backbone.saturating_add(encoders).saturating_mul(4);
        let sac = f32_bytes(&[self.meta_batch, self.batch_size, h.max(input), d, 6, 8]);
        let context = f32_bytes(&[self.meta_batch, self.embedding_batch_size, e.max(input), d, 2, 8]);
        params.saturating_add(sac).saturating_add(context)
    }

    /// [`MetaConfig::validate`], then refuses a config whose step would not fit in `memory`
    /// bytes (this machine's, [`crate::validate::machine_memory`]).
    pub fn validate_for(
        &self,
        obs_dim: usize,
        action_dim: usize,
        memory: Option<u64>,
    ) -> Result<(), InvalidValue> {
        self.validate()?;
        let keys = "net_size, encoder_size, hidden_layers, meta_batch, batch_size, embedding_batch_size";
        fits_in_memory(keys, self.memory_bytes(obs_dim, action_dim), memory)
    }

    /// The checkpoint labels selected by [`MetaConfig::checkpoints`], in order.
    pub fn checkpoint_labels(&self) -> Vec<u32> {
        let [start, stop, step] = self.checkpoints;
        (start..stop).step_by(step.max(1) as usize).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_values_follow_the_config_table() {
        let point = MetaConfig::reference("point-robot").unwrap();
        assert_eq!(
            (point.embedding_batch_size, point.num_iterations, point.brac.use_brac),
            (1024, 65, false)
        );
        assert_eq!(point.checkpoint_labels(), (2200..5000).step_by(200).collect::<Vec<_>>());
        assert_eq!(point.checkpoint_labels().len(), 14);
        let walker = MetaConfig::reference("walker-rand-params").unwrap();
        assert_eq!(
            (walker.latent_size, walker.use_next_obs_in_context, walker.brac.alpha_max),
            (40, true, 1e4)
        );
        assert_eq!(MetaConfig::reference("cheetah-vel").unwrap().checkpoint_labels().len(), 18);
        assert_eq!(MetaConfig::reference("hopper-rand-params").unwrap().checkpoint_labels().len(), 19);
        assert!(MetaConfig::reference("cartpole").is_none());
        assert_eq!(walker.sections["corro"]["cvae_hidden"].as_integer(), Some(128), "the family's value");
        for c in [point, walker] {
            c.validate().unwrap();
        }
    }

    #[test]
    fn validation_names_the_field() {
        let bad = |edit: fn(&mut MetaConfig)| {
            let mut c = MetaConfig::reference("cheetah-vel").unwrap();
            edit(&mut c);
            c.validate().unwrap_err()
        };
        assert_eq!(bad(|c| c.embedding_batch_size = 0).key, "embedding_batch_size");
        assert_eq!(bad(|c| c.checkpoints = [10, 5, 1]).key, "checkpoints");
        assert_eq!(bad(|c| c.brac.c_lr = -1.0).key, "brac.c_lr");
        let e = bad(|c| c.brac.c_lr = 0.0);
        assert_eq!(e.to_string(), "`brac.c_lr` = 0: must be a finite number > 0");
        let e = bad(|c| _ = c.sections.insert("meta_bach".into(), toml::Value::Integer(8)));
        assert_eq!((e.key.as_str(), e.rule.as_str()), ("meta_bach", "is not a key of the backbone's config"));
    }

    #[test]
    fn every_number_has_a_rule() {
        let cfg = MetaConfig::reference("cheetah-vel").unwrap();
        assert!(cfg.sections.is_empty(), "the method sections have tests of their own");
        let value = toml::Value::try_from(&cfg).unwrap();
        let mutations = crate::validate::tests::mutations(&value);
        assert!(mutations.len() > 25, "{}", mutations.len());
        for (key, bad) in mutations {
            // `checkpoints` are u32 labels: 2^40 does not even parse, which is a refusal too.
            let Ok(c) = bad.try_into::<MetaConfig>() else { continue };
            let e = c.validate().expect_err(&key);
            assert_eq!(e.key, key, "{e}");
        }
    }

    #[test]
    fn a_step_that_cannot_fit_is_refused_before_allocating() {
        let mut c = MetaConfig::reference("point-robot").unwrap();
        c.validate_for(6, 2, Some(8 << 30)).unwrap();
        c.net_size = 1 << 16;
        c.batch_size = 1 << 20;
        let e = c.validate_for(6, 2, Some(1 << 40)).unwrap_err().to_string();
        assert!(e.contains("net_size") && e.contains("GiB"), "{e}");
    }
}
