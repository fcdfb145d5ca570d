//! The worked example of docs/extending.md §A new method: a method with its own hyperparameter
//! and its own logged loss, in this one file plus its line in the registry. It is not a paper
//! method and no paper table runs it.
//!
//! FOCAL-pull is FOCAL (docs/methods.md §2.2) plus the term FOCAL's distance metric lacks
//! (docs/paper-vs-code.md §6.9): nothing in FOCAL pulls a task's transition embeddings
//! together. This method adds `pull_weight · mean_{t,i} ‖e_{t,i} − z_t‖²`, the mean squared
//! distance of each context embedding to its task's mean z, to the encoder loss. Everything
//! else is FOCAL's: CSRO's encoder, the DML term, no Bellman gradient, the online protocol.

use std::path::Path;

use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor};
use rand::RngCore;
use serde::{Deserialize, Serialize};

use super::csro::{self, Csro, CsroConfig};
use super::{
    Encoded, EncoderLoss, Gradients, Method, MethodConfig, MethodSpec, Representation, SectionSpec, TaskEncoder,
    TaskInference,
};
use crate::backbone::{CheckpointError, ContextLayout, LoggedLoss, MetaConfig, Protocol};
use crate::validate::{InvalidValue, Rules};

/// FOCAL-pull, registered as `focal-pull`.
pub const SPEC: MethodSpec = MethodSpec {
    name: "focal-pull",
    paper_name: "focal-pull",
    description: "Worked example (docs/extending.md), not a paper method: FOCAL plus a pull of each embedding toward its task's z; online prior protocol",
    section: "docs/extending.md §A new method",
    default_protocol: Protocol::Online,
    pretrains: false,
    sections: &[SectionSpec::of::<CsroConfig>(), SectionSpec::of::<PullConfig>()],
    logs: &[
        LoggedLoss { key: "z_loss", column: "Z Loss" },
        LoggedLoss { key: "pull_loss", column: "Pull Loss" },
    ],
    configure: |cfg| csro::encoder_switches(cfg, false, true, false),
    build,
};

/// The method's one hyperparameter, the `pull` section of a profile (`[train.point.pull]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PullConfig {
    /// Weight of the pull term (1).
    pub pull_weight: f64,
}

impl Default for PullConfig {
    fn default() -> Self {
        Self { pull_weight: 1.0 }
    }
}

impl MethodConfig for PullConfig {
    const SECTION: &'static str = "pull";

    fn validate(&self) -> Result<(), InvalidValue> {
        Rules::new(Self::SECTION).non_negative("pull_weight", self.pull_weight)
    }
}

/// Builds FOCAL's networks (CSRO's, with the CLUB net unused) and the pull weight.
pub fn build(
    cfg: &MetaConfig,
    layout: &ContextLayout,
    rng: &mut dyn RngCore,
    device: &Device,
) -> Box<dyn Method> {
    Box::new(FocalPull { focal: Csro::new(cfg, layout, rng, device), pull: cfg.section::<PullConfig>() })
}

/// `mean_{t,i} ‖e_{t,i} − z_t‖²` over `[T·N, L]` task-major embeddings and their `[T, L]` means,
/// summed over the L dimensions.
pub fn pull_term(embeddings: Tensor<2>, z: Tensor<2>) -> Tensor<1> {
    let [rows, l] = embeddings.dims();
    let tasks = z.dims()[0];
    let n = rows / tasks;
    let spread = embeddings.reshape([tasks, n, l]).sub(z.reshape([tasks, 1, l]));
    spread.square().sum_dim(2).mean()
}

/// FOCAL's encoder side with the pull term added.
#[derive(Debug)]
pub struct FocalPull {
    focal: Csro,
    pull: PullConfig,
}

impl TaskEncoder for FocalPull {
    fn encode(&self, context: Tensor<2>, tasks: usize, rng: &mut dyn RngCore) -> Encoded {
        self.focal.encode(context, tasks, rng)
    }

    fn encoder_loss(
        &mut self,
        encoded: &Encoded,
        context: &Tensor<2>,
        task_ids: &[usize],
        optim: &mut ModuleOptimizer,
        want_stats: bool,
    ) -> EncoderLoss {
        let mut out = self.focal.encoder_loss(encoded, context, task_ids, optim, want_stats);
        let term = pull_term(encoded.embeddings.clone(), encoded.z.clone()).mul_scalar(self.pull.pull_weight);
        out.add_term("pull_loss", term, want_stats);
        out
    }

    fn step_encoder(&mut self, grads: &mut Gradients, optim: &mut ModuleOptimizer) {
        self.focal.step_encoder(grads, optim);
    }
}

impl Method for FocalPull {
    fn representation(&mut self) -> Representation<'_> {
        Representation::Task(self)
    }

    fn inference(&self) -> Box<dyn TaskInference> {
        self.focal.inference()
    }

    fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        self.focal.save(dir)
    }

    fn load(&mut self, dir: &Path) -> Result<(), CheckpointError> {
        self.focal.load(dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{DType, TensorData};

    #[test]
    fn the_pull_term_matches_a_hand_value() {
        let d = Device::flex();
        let t = |v: &[f64], shape: [usize; 2]| Tensor::from_data(TensorData::new(v.to_vec(), shape), (&d, DType::F64));
        // Two tasks of two rows, L = 2: each row sits ±(1, 2) and ±(0, 3) from its task's mean.
        let e = t(&[1.0, 2.0, -1.0, -2.0, 5.0, 3.0, 5.0, -3.0], [4, 2]);
        let z = t(&[0.0, 0.0, 5.0, 0.0], [2, 2]);
        let v = pull_term(e, z).into_data().convert::<f64>().try_to_vec::<f64>().unwrap()[0];
        assert!((v - (5.0 + 5.0 + 9.0 + 9.0) / 4.0).abs() < 1e-12, "{v}");
    }

    #[test]
    fn its_section_validates_and_its_loss_is_logged() {
        let e = PullConfig { pull_weight: -1.0 }.validate().unwrap_err();
        assert_eq!(e.to_string(), "`pull.pull_weight` = -1: must be a finite number ≥ 0");
        crate::validate::tests::every_number_has_a_rule(&PullConfig::default(), 1);
        let cfg = SPEC.configured(&MetaConfig::reference("point-robot").unwrap()).unwrap();
        assert_eq!(cfg.section::<PullConfig>(), PullConfig::default());
        assert!(!cfg.section::<CsroConfig>().use_club && cfg.section::<CsroConfig>().use_dml);
    }
}
