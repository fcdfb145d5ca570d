//! UNICORN's hyperparameters, the `unicorn` section (docs/methods.md §10.2, §10.3): which
//! objective trains the encoder, β, the encoder's noise switch and the widths of the decoder and
//! the classifier. The authors' per-env configs state β for each of their families; on omrl's
//! families the default is their reward-varying families' value and Hopper and Walker state
//! their own in their references (docs/methods.md §10.2 "β per family").

use serde::{Deserialize, Serialize};

use crate::backbone::MethodConfig;
use crate::validate::{InvalidValue, MAX_WIDTH, Rules};

/// What trains UNICORN's encoder (docs/methods.md §10.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnicornObjective {
    /// UNICORN-SS, the authors' code (`use_decoder=True`): `β·DML + L_recon`.
    SelfSupervised,
    /// UNICORN-SUP, the paper only: cross-entropy of a classifier of the train-task id from z,
    /// in place of both terms.
    Supervised,
}

/// UNICORN's encoder objective (docs/methods.md §10.2, §10.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnicornConfig {
    /// The objective; each registered variant sets its own (`configure`).
    pub objective: UnicornObjective,
    /// β, the weight of the DML term (`beta_encoder`: 0.15 on the authors' cheetah-vel and
    /// ant-dir, 1.5 hopper, 0.7 walker); UNICORN-SS only.
    pub beta: f64,
    /// The authors' stochastic encoder (`enc_stochastic`, on in every config): a learned
    /// log-variance, `tanh(e + σ·ε)` per transition, z sampled at test time too. Off: CSRO's
    /// deterministic tanh encoder.
    pub stochastic: bool,
    /// Width H of the two hidden layers of each decoder head and of the classifier (the authors'
    /// H: 64 cheetah and ant, 128 hopper and walker).
    pub decoder_hidden: usize,
    /// Logits of UNICORN-SUP's classifier: at least the number of train tasks (30 on every
    /// family of 40 tasks).
    pub sup_classes: usize,
}

impl Default for UnicornConfig {
    /// The authors' cheetah-vel config: β = 0.15, the stochastic encoder, H = 64.
    fn default() -> Self {
        Self {
            objective: UnicornObjective::SelfSupervised,
            beta: 0.15,
            stochastic: true,
            decoder_hidden: 64,
            sup_classes: 30,
        }
    }
}

impl MethodConfig for UnicornConfig {
    const SECTION: &'static str = "unicorn";

    fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new(Self::SECTION);
        r.non_negative("beta", self.beta)?;
        r.count("decoder_hidden", self.decoder_hidden, MAX_WIDTH)?;
        r.count("sup_classes", self.sup_classes, MAX_WIDTH)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::MetaConfig;

    #[test]
    fn every_number_has_a_rule() {
        crate::validate::tests::every_number_has_a_rule(&UnicornConfig::default(), 3);
    }

    #[test]
    fn errors_name_the_key_and_the_rule() {
        let e = UnicornConfig { beta: -0.5, ..UnicornConfig::default() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "`unicorn.beta` = -0.5: must be a finite number ≥ 0");
        let e = UnicornConfig { decoder_hidden: 0, ..UnicornConfig::default() }.validate().unwrap_err();
        assert_eq!(e.key, "unicorn.decoder_hidden");
        let e = UnicornConfig { sup_classes: 0, ..UnicornConfig::default() }.validate().unwrap_err();
        assert_eq!(e.key, "unicorn.sup_classes");
        UnicornConfig { beta: 0.0, ..UnicornConfig::default() }.validate().unwrap();
    }

    #[test]
    fn families_without_a_value_get_the_default() {
        for family in ["point-robot", "sparse-point-robot", "cheetah-vel"] {
            let c = MetaConfig::reference(family).unwrap().section::<UnicornConfig>();
            assert_eq!(c, UnicornConfig::default(), "{family}");
        }
    }
}
