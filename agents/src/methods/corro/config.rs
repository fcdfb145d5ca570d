//! CORRO's hyperparameters, the `corro` section (docs/methods.md §3.2, §3.3, §3.5): the negative
//! source, the InfoNCE pre-training and the CVAE. A family states its own CVAE widths in its
//! reference (Hopper and Walker: 128 hidden, 64 latent).

use serde::{Deserialize, Serialize};

use crate::backbone::MethodConfig;
use crate::validate::{InvalidValue, MAX_BATCH, MAX_STEPS, MAX_WIDTH, Rules};

/// Where CORRO's InfoNCE negatives get their `(r, s')` (docs/methods.md §3.2 `create_negatives`);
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

/// CORRO's pre-training (docs/methods.md §3.3, §3.5 stages A and B): the negative generator and the
/// InfoNCE encoder, both run before meta-training on the train tasks only; meta-training then
/// keeps the encoder frozen (stage C).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorroConfig {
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
    /// CVAE Adam steps: a fixed budget in place of CORRO's 100 epochs (docs/methods.md §3.5; CORRO's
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

impl Default for CorroConfig {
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

impl MethodConfig for CorroConfig {
    const SECTION: &'static str = "corro";

    fn validate(&self) -> Result<(), InvalidValue> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::MetaConfig;

    #[test]
    fn every_number_has_a_rule() {
        crate::validate::tests::every_number_has_a_rule(&CorroConfig::default(), 11);
    }

    #[test]
    fn families_state_their_widths_and_errors_name_the_key() {
        let walker = MetaConfig::reference("walker-rand-params").unwrap().section::<CorroConfig>();
        assert_eq!((walker.cvae_hidden, walker.cvae_latent), (128, 64));
        let e = CorroConfig { temperature: 0.0, ..CorroConfig::default() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "`corro.temperature` = 0: must be a finite number > 0");
    }
}
