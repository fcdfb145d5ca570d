//! CSRO's hyperparameters, the `csro` section (docs/backbone.md §3.3 steps 7–10,
//! docs/configs.md §5.2), with the paper-vs-code options of docs/paper-vs-code.md §6.7 and §6.9.
//! FOCAL, the "w/o minMI" ablation and the deterministic OffPearl are this section with switches
//! off. A family states its own λ in its reference (Point-Robot 25, Hopper and Walker 25).

use serde::{Deserialize, Serialize};

use crate::backbone::{MetaConfig, MethodConfig};
use crate::validate::{InvalidValue, Rules};

/// The variational family of CSRO's CLUB network `q_ψ(z | s, a)` (docs/backbone.md §3.3 step 7,
/// docs/paper-vs-code.md §6.7).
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

/// How the distance-metric (DML) loss averages its pair terms (docs/backbone.md §3.3 step 10,
/// docs/paper-vs-code.md §6.9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DmlAveraging {
    /// The code: `pos/(n_pos + 1e-3) + neg/(n_neg + 1e-3)`.
    Separate,
    /// The FOCAL paper's form, one mean over all pairs: `(pos + neg)/(n_pos + n_neg)`.
    Joint,
}

/// CSRO's encoder objective (docs/backbone.md §3.3 steps 7–10, docs/configs.md §5.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsroConfig {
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

impl Default for CsroConfig {
    /// The reference's MuJoCo defaults (`configs/default.py`): both terms on, λ = 10.
    fn default() -> Self {
        Self {
            use_club: true,
            use_dml: true,
            club_loss_weight: 10.0,
            club_model_loss_weight: 10.0,
            z_loss_weight: 10.0,
            club_variance: ClubVariance::Reference,
            dml_averaging: DmlAveraging::Separate,
        }
    }
}

impl MethodConfig for CsroConfig {
    const SECTION: &'static str = "csro";

    fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("csro");
        r.non_negative("club_loss_weight", self.club_loss_weight)?;
        r.non_negative("club_model_loss_weight", self.club_model_loss_weight)?;
        r.non_negative("z_loss_weight", self.z_loss_weight)
    }
}

/// Sets the switches of the CSRO-family encoder objective (docs/backbone.md §3.6): the CLUB
/// (minMI) term, the DML term, and the Bellman gradient into the encoder.
pub fn encoder_switches(cfg: &mut MetaConfig, use_club: bool, use_dml: bool, allow_backward_z: bool) {
    cfg.edit(|c: &mut CsroConfig| (c.use_club, c.use_dml) = (use_club, use_dml));
    cfg.allow_backward_z = allow_backward_z;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_number_has_a_rule() {
        crate::validate::tests::every_number_has_a_rule(&CsroConfig::default(), 3);
    }

    #[test]
    fn a_family_sets_its_lambda_and_a_profile_can_override_it() {
        let point = MetaConfig::reference("point-robot").unwrap();
        assert_eq!(point.section::<CsroConfig>().club_loss_weight, 25.0);
        assert_eq!(MetaConfig::reference("cheetah-vel").unwrap().section::<CsroConfig>(), CsroConfig::default());
        let mut c = point;
        encoder_switches(&mut c, false, true, true);
        let s = c.section::<CsroConfig>();
        assert!(!s.use_club && s.use_dml && c.allow_backward_z && s.club_loss_weight == 25.0);
        let e = CsroConfig { z_loss_weight: -1.0, ..CsroConfig::default() }.validate().unwrap_err();
        assert_eq!(e.key, "csro.z_loss_weight");
    }
}
