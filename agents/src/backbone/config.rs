//! Hyper-parameters of offline meta-training on the common backbone (reference-csro.md §3.4,
//! §3.5, §5.1, §5.2), with the paper-vs-code options of §6 items 6–10.

use serde::{Deserialize, Serialize};

use crate::validate::{
    InvalidValue, MAX_BATCH, MAX_LAYERS, MAX_STEPS, MAX_WIDTH, Rules, f32_bytes, fits_in_memory,
};

/// The BRAC behaviour-regularisation part of the backbone (reference-csro.md §3.3 steps 4, 5,
/// 14, 15; §6 items 11–14).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BracConfig {
    /// Regularise the policy by `α·D̂_KL` (`use_brac`; off for Point-Robot). When off, omrl skips
    /// the dual critic and α work entirely; the reference computes them every step and throws
    /// them away (§6 item 12), which changes no result.
    pub use_brac: bool,
    /// Dual-critic Adam steps per training step (`c_iter`, 3); the 2nd and later each use a
    /// freshly sampled SAC batch.
    pub c_iter: usize,
    /// Adam learning rate of the dual critic (`c_lr`, 1e-4).
    pub c_lr: f64,
    /// Weight of the dual critic's output-magnitude penalty (the reference's "gradient
    /// penalty", §6 item 11; 5).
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

/// The variational family of CSRO's CLUB network `q_ψ(z | s, a)` (reference-csro.md §3.3 step 7,
/// §6 item 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClubVariance {
    /// The code: tanh on all 2L outputs, mean = first half ∈ [−1, 1], variance =
    /// softplus(second half) ∈ [0.313, 1.313].
    Reference,
    /// The CLUB paper's estimator (Cheng et al. 2020), which the CSRO paper cites: linear mean,
    /// log-variance = tanh(second half), variance = exp(log-variance).
    Standard,
}

/// How the distance-metric (DML) loss averages its pair terms (reference-csro.md §3.3 step 10,
/// §6 item 9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DmlAveraging {
    /// The code: `pos/(n_pos + 1e-3) + neg/(n_neg + 1e-3)`.
    Separate,
    /// The FOCAL paper's form, one mean over all pairs: `(pos + neg)/(n_pos + n_neg)`.
    Joint,
}

/// CSRO's encoder objective (reference-csro.md §3.3 steps 7–10, §5.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsroObjective {
    /// Train q_ψ and add the minMI (CLUB) term to the encoder loss (`use_club`).
    pub use_club: bool,
    /// Add the FOCAL distance-metric term (`use_FOCAL_cl`, the paper's maxMI).
    pub use_dml: bool,
    /// λ, weight of the minMI term (`club_loss_weight`: point 25, cheetah 10, ant/humanoid 50,
    /// hopper/walker 25).
    pub club_loss_weight: f64,
    /// Weight of q_ψ's NLL (`club_model_loss_weight`, 10).
    pub club_model_loss_weight: f64,
    /// Weight of the DML term (`z_loss_weight`, 10).
    pub z_loss_weight: f64,
    /// q_ψ's variational family.
    pub club_variance: ClubVariance,
    /// DML pair averaging.
    pub dml_averaging: DmlAveraging,
}

impl CsroObjective {
    /// Checks the section's values (`csro.…`).
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("csro");
        r.non_negative("club_loss_weight", self.club_loss_weight)?;
        r.non_negative("club_model_loss_weight", self.club_model_loss_weight)?;
        r.non_negative("z_loss_weight", self.z_loss_weight)
    }
}

/// Offline PEARL's encoder objective (baselines.md §1.2): the KL of the product-of-Gaussians
/// posterior to the prior, added to the encoder loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PearlObjective {
    /// Weight of the KL term (`kl_lambda`, 0.1), summed over tasks and latent dims as PEARL does.
    pub kl_lambda: f64,
    /// Standard deviation of the Gaussian prior: 1 (PEARL); FOCAL/CSRO/IDAQ's unused
    /// `compute_kl_div` has 0.05.
    pub prior_std: f64,
}

impl Default for PearlObjective {
    fn default() -> Self {
        Self { kl_lambda: 0.1, prior_std: 1.0 }
    }
}

impl PearlObjective {
    /// Checks the section's values (`pearl.…`).
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("pearl");
        r.non_negative("kl_lambda", self.kl_lambda)?;
        r.positive("prior_std", self.prior_std)
    }
}

/// Which reward the critic learns from on a sparse family (baselines.md §7 `critic_reward`);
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

/// Where CORRO's InfoNCE negatives get their `(r, s')` (baselines.md §3.2 `create_negatives`);
/// every negative keeps its query's `(s, a)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CorroNegatives {
    /// `(s', r)` decoded by the CVAE from a fresh latent `u ~ N(0, I)` per negative (CORRO's
    /// default, `generative`).
    Generative,
    /// `s' = s'_q` and `r = r_q + N(0, reward_std²)` (`reward_randomize`); no CVAE is trained.
    RewardRandomize,
}

/// CORRO's pre-training (baselines.md §3.3, §3.5 stages A and B): the negative generator and the
/// InfoNCE encoder, both run before meta-training on the train tasks only; meta-training then
/// keeps the encoder frozen (stage C).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorroObjective {
    /// Negative source.
    pub negatives: CorroNegatives,
    /// InfoNCE Adam steps on the encoder (`rl_updates_per_iter × num_iters` = 200k).
    pub encoder_steps: usize,
    /// Queries per InfoNCE step (`contrastive_batch_size`, 64).
    pub queries: usize,
    /// Negatives per query (`n_negative_per_positive`, 16).
    pub negatives_per_query: usize,
    /// InfoNCE temperature τ (`infonce_temp`, 0.1).
    pub temperature: f64,
    /// Reward noise of the `reward_randomize` negatives (`reward_std`, 0.5).
    pub reward_std: f64,
    /// Adam learning rate of the encoder and the CVAE (`encoder_lr`, 3e-4).
    pub lr: f64,
    /// CVAE Adam steps: a fixed budget in place of CORRO's 100 epochs (baselines.md §3.5; CORRO's
    /// own cheetah default loads epoch 5).
    pub cvae_steps: usize,
    /// CVAE batch (128).
    pub cvae_batch: usize,
    /// Width of the CVAE's one hidden layer (64 point/cheetah, 128 ant/hopper/walker).
    pub cvae_hidden: usize,
    /// CVAE latent width (5 point/cheetah, 64 ant/hopper/walker).
    pub cvae_latent: usize,
    /// β, weight of the CVAE's KL term (0.2).
    pub cvae_beta: f64,
    /// Pool the embeddings by CORRO's softmax attention, trained by the critic loss, instead of
    /// CSRO's mean (docs/corro.md). Off by default.
    #[serde(default)]
    pub attention: bool,
}

impl Default for CorroObjective {
    /// CORRO's Point-Robot and Half-Cheetah-Vel values.
    fn default() -> Self {
        Self {
            negatives: CorroNegatives::Generative,
            encoder_steps: 200_000,
            queries: 64,
            negatives_per_query: 16,
            temperature: 0.1,
            reward_std: 0.5,
            lr: 3e-4,
            cvae_steps: 20_000,
            cvae_batch: 128,
            cvae_hidden: 64,
            cvae_latent: 5,
            cvae_beta: 0.2,
            attention: false,
        }
    }
}

impl CorroObjective {
    /// Checks the section's values (`corro.…`).
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("corro");
        r.count_or_zero("encoder_steps", self.encoder_steps, MAX_STEPS)?;
        r.count("queries", self.queries, MAX_BATCH)?;
        r.count("negatives_per_query", self.negatives_per_query, MAX_BATCH)?;
        r.positive("temperature", self.temperature)?;
        r.non_negative("reward_std", self.reward_std)?;
        r.positive("lr", self.lr)?;
        r.count_or_zero("cvae_steps", self.cvae_steps, MAX_STEPS)?;
        r.count("cvae_batch", self.cvae_batch, MAX_BATCH)?;
        r.count("cvae_hidden", self.cvae_hidden, MAX_WIDTH)?;
        r.count("cvae_latent", self.cvae_latent, MAX_WIDTH)?;
        r.non_negative("cvae_beta", self.cvae_beta)
    }
}

/// BOReL's belief VAE and its pre-training (baselines.md §4.1–§4.2, §4.4): the recurrent encoder
/// over `(a, s', r)`, the decoders, the ELBO weights and the epoch schedule, trained on the train
/// tasks before meta-training and frozen after.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BorelObjective {
    /// Belief width (`task_embedding_size`, 5); the backbone sees `[μ, log σ²]`, twice as wide.
    pub latent: usize,
    /// Action embedding width (16).
    pub action_embed: usize,
    /// State embedding width (32).
    pub state_embed: usize,
    /// Reward embedding width (16).
    pub reward_embed: usize,
    /// GRU hidden width (128).
    pub gru_hidden: usize,
    /// Hidden layers of each decoder (`[32, 32]`).
    pub decoder_hidden: Vec<usize>,
    /// Decode s' too (`decode_state`): BOReL ships no config for the dynamics-varying hopper and
    /// walker; baselines.md §4.4 recommends it there (off elsewhere).
    pub decode_state: bool,
    /// Weight of the reward reconstruction (`rew_loss_coeff`, 1).
    pub reward_loss_weight: f64,
    /// Weight of the state reconstruction (`state_loss_coeff`, 1).
    pub state_loss_weight: f64,
    /// Weight of the KL terms (`kl_weight`, 0.05).
    pub kl_weight: f64,
    /// Episodes per training sequence: 2 consecutive same-checkpoint episodes with the hidden
    /// state carried across the join (BOReL's `max_rollouts_per_task`, the default), or 1.
    pub sequence_episodes: usize,
    /// Passes over the train sequences (`num_iters`, 100).
    pub epochs: usize,
    /// Sequences per task in one step (`vae_batch_num_rollouts_per_task`, 8).
    pub sequences_per_batch: usize,
    /// Tasks in one step (`tasks_batch_size`: point 8, cheetah 4).
    pub tasks_per_batch: usize,
    /// Decode from this many latents per sequence, drawn with replacement and shared by the
    /// batch (VariBAD's `vae_subsample_elbos`); `None` decodes from all of them (BOReL).
    pub subsample_elbos: Option<usize>,
    /// Adam learning rate of the VAE (`lr_vae`, 3e-4).
    pub lr: f64,
}

impl Default for BorelObjective {
    /// BOReL's Half-Cheetah-Vel values.
    fn default() -> Self {
        Self {
            latent: 5,
            action_embed: 16,
            state_embed: 32,
            reward_embed: 16,
            gru_hidden: 128,
            decoder_hidden: vec![32, 32],
            decode_state: false,
            reward_loss_weight: 1.0,
            state_loss_weight: 1.0,
            kl_weight: 0.05,
            sequence_episodes: 2,
            epochs: 100,
            sequences_per_batch: 8,
            tasks_per_batch: 4,
            subsample_elbos: None,
            lr: 3e-4,
        }
    }
}

impl BorelObjective {
    /// Checks the section's values (`borel.…`); the decoders need at least one hidden layer.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("borel");
        r.count("latent", self.latent, MAX_WIDTH)?;
        r.count("action_embed", self.action_embed, MAX_WIDTH)?;
        r.count("state_embed", self.state_embed, MAX_WIDTH)?;
        r.count("reward_embed", self.reward_embed, MAX_WIDTH)?;
        r.count("gru_hidden", self.gru_hidden, MAX_WIDTH)?;
        r.count("decoder_hidden (layers)", self.decoder_hidden.len(), MAX_LAYERS)?;
        for (i, &w) in self.decoder_hidden.iter().enumerate() {
            r.count(&format!("decoder_hidden[{i}]"), w, MAX_WIDTH)?;
        }
        r.non_negative("reward_loss_weight", self.reward_loss_weight)?;
        r.non_negative("state_loss_weight", self.state_loss_weight)?;
        r.non_negative("kl_weight", self.kl_weight)?;
        if !(1..=2).contains(&self.sequence_episodes) {
            return Err(r.invalid("sequence_episodes", self.sequence_episodes, "must be 1 or 2"));
        }
        r.count("epochs", self.epochs, MAX_STEPS)?;
        r.count("sequences_per_batch", self.sequences_per_batch, MAX_BATCH)?;
        r.count("tasks_per_batch", self.tasks_per_batch, MAX_BATCH)?;
        if let Some(k) = self.subsample_elbos {
            r.count("subsample_elbos", k, MAX_BATCH)?;
        }
        r.positive("lr", self.lr)
    }
}

/// A method-specific section of [`MetaConfig`] (see `MethodSpec::reads`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// `pearl`, read by OffPearl.
    Pearl,
    /// `corro`, read by CORRO.
    Corro,
    /// `borel`, read by BOReL.
    Borel,
}

/// Everything that defines offline meta-training on one family (reference-csro.md §3, §5).
///
/// Read from TOML profiles as overrides of [`MetaConfig::reference`], so unknown keys are
/// rejected; [`MetaConfig::validate`] checks ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetaConfig {
    /// Tasks per meta-batch T (`meta_batch`: 16, ant 10), drawn without replacement.
    pub meta_batch: usize,
    /// SAC transitions per task B (`batch_size`, 256).
    pub batch_size: usize,
    /// Context transitions per task N (`embedding_batch_size`: point 1024, cheetah 100, ant 512,
    /// others 256).
    pub embedding_batch_size: usize,
    /// Context rows are `[s, a, r, s']` instead of `[s, a, r]` (`use_next_obs_in_context`: true
    /// for hopper and walker only; the paper's Figure 2 always uses s', §6 item 6).
    pub use_next_obs_in_context: bool,
    /// Mark the last stored row of every episode terminal, time-limit ends included, as the
    /// reference's loader does (§2.5, §6 item 16); `false` marks only true terminations.
    pub terminal_on_timeout: bool,
    /// The critic's reward on sparse families (ignored on dense ones).
    #[serde(default)]
    pub critic_reward: CriticReward,
    /// Checkpoint labels the training data is drawn from, as Python's `range(start, stop, step)`
    /// (`train_epoch` / `eval_epoch`, §2.5). Only stochastic episodes are used (`sample = 1`).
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
    /// (`allow_backward_z`, false; §3.3 step 3).
    pub allow_backward_z: bool,
    /// Behaviour regularisation.
    pub brac: BracConfig,
    /// CSRO's encoder objective.
    pub csro: CsroObjective,
    /// Offline PEARL's encoder objective (used only by the `offpearl` method).
    #[serde(default)]
    pub pearl: PearlObjective,
    /// CORRO's pre-training (used only by the `corro` methods).
    #[serde(default)]
    pub corro: CorroObjective,
    /// BOReL's belief VAE (used only by the `borel` method).
    #[serde(default)]
    pub borel: BorelObjective,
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
        csro: CsroObjective {
            use_club: true,
            use_dml: true,
            club_loss_weight: 10.0,
            club_model_loss_weight: 10.0,
            z_loss_weight: 10.0,
            club_variance: ClubVariance::Reference,
            dml_averaging: DmlAveraging::Separate,
        },
        pearl: PearlObjective::default(),
        corro: CorroObjective::default(),
        borel: BorelObjective::default(),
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
        self.csro.validate()?;
        self.pearl.validate()?;
        self.corro.validate()?;
        self.borel.validate()?;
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

    /// The config with every method-specific section not in `reads` at its default: what defines
    /// a run of a method that reads only those (so a profile override of another method's section
    /// does not make older runs "different").
    pub fn without_unread(&self, reads: &[Section]) -> Self {
        let mut c = self.clone();
        if !reads.contains(&Section::Pearl) {
            c.pearl = PearlObjective::default();
        }
        if !reads.contains(&Section::Corro) {
            c.corro = CorroObjective::default();
        }
        if !reads.contains(&Section::Borel) {
            c.borel = BorelObjective::default();
        }
        c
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
        assert_eq!(walker.corro.cvae_hidden, 128);
        assert!(MetaConfig::reference("ant-goal").is_none(), "no env yet, so no config");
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
        let e = bad(|c| c.corro.temperature = 0.0);
        assert_eq!(e.to_string(), "`corro.temperature` = 0: must be a finite number > 0");
        assert_eq!(bad(|c| c.pearl.prior_std = 0.0).key, "pearl.prior_std");
        assert_eq!(bad(|c| c.borel.decoder_hidden.clear()).key, "borel.decoder_hidden (layers)");
    }

    #[test]
    fn every_number_has_a_rule() {
        let mut cfg = MetaConfig::reference("cheetah-vel").unwrap();
        cfg.borel.subsample_elbos = Some(4);
        let value = toml::Value::try_from(&cfg).unwrap();
        let mutations = crate::validate::tests::mutations(&value);
        assert!(mutations.len() > 60, "{}", mutations.len());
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
