//! BOReL's hyperparameters, the `borel` section (docs/methods.md §4.1, §4.2, §4.4): the belief
//! VAE's widths, its ELBO weights and its pre-training schedule. Point-Robot states its own task
//! batch (8) in its reference.

use serde::{Deserialize, Serialize};

use crate::backbone::MethodConfig;
use crate::validate::{InvalidValue, MAX_BATCH, MAX_LAYERS, MAX_STEPS, MAX_WIDTH, Rules};

/// BOReL's belief VAE and its pre-training (docs/methods.md §4.1–§4.2, §4.4): the recurrent encoder
/// over `(a, s', r)`, the decoders, the ELBO weights and the epoch schedule, trained on the train
/// tasks before meta-training and frozen after.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BorelConfig {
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
    /// walker; docs/methods.md §4.4 recommends it there (off elsewhere).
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

impl Default for BorelConfig {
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

impl MethodConfig for BorelConfig {
    const SECTION: &'static str = "borel";

    /// Checks the section's values (`borel.…`); the decoders need at least one hidden layer.
    fn validate(&self) -> Result<(), InvalidValue> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::MetaConfig;

    #[test]
    fn every_number_has_a_rule() {
        let cfg = BorelConfig { subsample_elbos: Some(4), ..BorelConfig::default() };
        crate::validate::tests::every_number_has_a_rule(&cfg, 14);
    }

    #[test]
    fn empty_decoders_are_refused_and_point_robot_sets_its_batch() {
        let e = BorelConfig { decoder_hidden: vec![], ..BorelConfig::default() }.validate().unwrap_err();
        assert_eq!(e.key, "borel.decoder_hidden (layers)");
        assert_eq!(MetaConfig::reference("point-robot").unwrap().section::<BorelConfig>().tasks_per_batch, 8);
    }
}
