//! Offline PEARL on the CSRO backbone (docs/methods.md §1.2): the encoder outputs a Gaussian factor
//! `(μ_n, σ²_n)` per transition, the task posterior is their product, z is a reparameterised
//! sample of it, and the encoder is trained by the Bellman error (Q1/Q2 see the un-detached z,
//! the encoder steps after Q) plus `kl_lambda·KL(q(z|c) ‖ N(0, prior_std²))`. At test time z₀ is
//! a prior sample and every posterior is sampled (docs/methods.md §1.2 "Test").
//!
//! The deterministic form (`offpearl-det`, ERTRL's OfflinePearl, docs/methods.md §0) reuses CSRO's
//! tanh-mean encoder trained by the Bellman error alone, with no KL.

use std::path::Path;

use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use rand::RngCore;

use super::{
    Encoded, EncoderLoss, Gradients, Method, MethodSpec, Representation, TaskEncoder, TaskInference,
    context_rows, csro,
};
use crate::backbone::{CheckpointError, ContextLayout, MetaConfig, MethodConfig, load_module, save_module};
use crate::backbone::{LoggedLoss, Protocol, SectionSpec};
use crate::validate::{InvalidValue, Rules};
use serde::{Deserialize, Serialize};
use crate::nn::ops::{self, softplus};
use crate::nn::{Mlp, MlpConfig, MlpInit, host, normal, normal_noise};

/// Offline PEARL, probabilistic encoder (the paper's OffPearl).
pub const SPEC: MethodSpec = MethodSpec {
    name: "offpearl",
    paper_name: "offpearl",
    description: "Offline PEARL: product-of-Gaussians encoder, KL to the prior + Bellman gradient; online prior protocol",
    section: "docs/methods.md §1.2",
    default_protocol: Protocol::Online,
    pretrains: false,
    sections: &[SectionSpec::of::<PearlConfig>()],
    logs: &[LoggedLoss { key: "kl_loss", column: "KL Loss" }],
    // The Bellman error reaches the encoder; PEARL's only encoder term is the KL.
    configure: |cfg| cfg.allow_backward_z = true,
    build,
};

/// OffPearl, deterministic encoder (`pearl_deterministic`).
pub const DETERMINISTIC: MethodSpec = MethodSpec {
    name: "offpearl-det",
    // The paper does not say which form its OffPearl ran, so both are held to its numbers
    // (docs/methods.md §8).
    paper_name: "offpearl",
    description: "Offline PEARL, deterministic form (ERTRL): mean tanh encoder trained by the Bellman error; online prior protocol",
    section: "docs/methods.md §0, §1.2 (pearl_deterministic)",
    default_protocol: Protocol::Online,
    pretrains: false,
    sections: csro::SECTIONS,
    logs: csro::LOGS,
    configure: |cfg| csro::encoder_switches(cfg, false, false, true),
    build: csro::build,
};

/// Offline PEARL's encoder objective (docs/methods.md §1.2): the KL of the product-of-Gaussians
/// posterior to the prior, added to the encoder loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PearlConfig {
    /// Weight of the KL term (`kl_lambda`, 0.1), summed over tasks and latent dims as PEARL does.
    pub kl_lambda: f64,
    /// Standard deviation of the Gaussian prior: 1 (PEARL); FOCAL/CSRO/IDAQ's unused
    /// `compute_kl_div` has 0.05.
    pub prior_std: f64,
}

impl Default for PearlConfig {
    fn default() -> Self {
        Self { kl_lambda: 0.1, prior_std: 1.0 }
    }
}

impl MethodConfig for PearlConfig {
    const SECTION: &'static str = "pearl";

    fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("pearl");
        r.non_negative("kl_lambda", self.kl_lambda)?;
        r.positive("prior_std", self.prior_std)
    }
}

/// PEARL's variance floor (`torch.clamp(sigma_squared, min=1e-7)`).
const MIN_VARIANCE: f64 = 1e-7;

/// Builds the probabilistic encoder (CSRO's 200×3 MLP with a 2L identity output).
pub fn build(
    cfg: &MetaConfig,
    layout: &ContextLayout,
    mut rng: &mut dyn RngCore,
    device: &Device,
) -> Box<dyn Method> {
    let hidden = vec![cfg.encoder_size; cfg.hidden_layers];
    let encoder =
        MlpConfig::new(layout.width(), &hidden, 2 * cfg.latent_size).init(MlpInit::RLKIT, &mut rng, device);
    Box::new(Pearl {
        encoder,
        objective: cfg.section::<PearlConfig>(),
        latent: cfg.latent_size,
        context_lr: cfg.context_lr,
    })
}

/// The probabilistic encoder and its objective.
#[derive(Debug)]
pub struct Pearl {
    encoder: Mlp,
    objective: PearlConfig,
    latent: usize,
    context_lr: f64,
}

const NETS_FILE: &str = "pearl.bpk";

/// Per-task product of the transition Gaussians (PEARL's `_product_of_gaussians`):
/// `σ² = 1/Σ_n σ_n⁻²`, `μ = σ²·Σ_n μ_n/σ²_n`, from outputs `[T·N, 2L]`; returns `[T, L]` each.
pub fn product_of_gaussians(outputs: Tensor<2>, tasks: usize) -> (Tensor<2>, Tensor<2>) {
    let [rows, width] = outputs.dims();
    let (n, l) = (rows / tasks, width / 2);
    let mu = outputs.clone().narrow(1, 0, l).reshape([tasks, n, l]);
    let var = softplus(outputs.narrow(1, l, l)).clamp_min(MIN_VARIANCE).reshape([tasks, n, l]);
    let precision = var.recip();
    let post_var = precision.clone().sum_dim(1).recip();
    let post_mean = post_var.clone().mul(mu.mul(precision).sum_dim(1));
    (post_mean.reshape([tasks, l]), post_var.reshape([tasks, l]))
}

/// `Σ_{t,l} KL(N(μ, σ²) ‖ N(0, s²))` = `Σ ½(σ²/s² + μ²/s² − 1 − log(σ²/s²))`.
pub fn kl_to_prior(mean: Tensor<2>, var: Tensor<2>, prior_std: f64) -> Tensor<1> {
    let s2 = prior_std * prior_std;
    let ratio = var.div_scalar(s2);
    let terms = ratio.clone().add(mean.square().div_scalar(s2)).sub_scalar(1.0).sub(ops::log(ratio));
    terms.sum().mul_scalar(0.5)
}

impl TaskEncoder for Pearl {
    fn encode(&self, context: Tensor<2>, tasks: usize, rng: &mut dyn RngCore) -> Encoded {
        let embeddings = self.encoder.forward(context);
        let (mean, var) = product_of_gaussians(embeddings.clone(), tasks);
        let eps = normal_noise(tasks, self.latent, &mut &mut *rng, &mean.device());
        let z = mean.clone().add(ops::sqrt(var.clone()).mul(eps));
        Encoded { embeddings, z, posterior: Some((mean, var)) }
    }

    fn encoder_loss(
        &mut self,
        encoded: &Encoded,
        _context: &Tensor<2>,
        _task_ids: &[usize],
        _optim: &mut ModuleOptimizer,
        want_stats: bool,
    ) -> EncoderLoss {
        let (mean, var) = encoded.posterior.clone().expect("the PEARL encoder returns its posterior");
        let kl = kl_to_prior(mean, var, self.objective.prior_std).mul_scalar(self.objective.kl_lambda);
        let mut out = EncoderLoss::default();
        out.add_term("kl_loss", kl, want_stats);
        out
    }

    fn step_encoder(&mut self, grads: &mut Gradients, optim: &mut ModuleOptimizer) {
        let g = GradientsParams::from_module(grads, &self.encoder);
        self.encoder = optim.step(self.context_lr, self.encoder.clone(), g);
    }
}

impl Method for Pearl {
    fn representation(&mut self) -> Representation<'_> {
        Representation::Task(self)
    }

    fn inference(&self) -> Box<dyn TaskInference> {
        Box::new(GaussianPosterior { encoder: self.encoder.valid(), latent: self.latent })
    }

    fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        save_module(&self.encoder, &dir.join(NETS_FILE))
    }

    fn load(&mut self, dir: &Path) -> Result<(), CheckpointError> {
        load_module(&mut self.encoder, &dir.join(NETS_FILE))
    }
}

/// Test-time PEARL: z₀ ~ N(0, I), then samples of the product-of-Gaussians posterior, each
/// redrawn after every trajectory (docs/reproducing.md, "Test-time details").
#[derive(Debug, Clone)]
pub struct GaussianPosterior {
    encoder: Mlp,
    latent: usize,
}

impl TaskInference for GaussianPosterior {
    fn samples_z(&self) -> bool {
        true
    }

    fn prior(&self, rng: &mut dyn RngCore) -> Vec<f32> {
        (0..self.latent).map(|_| normal(rng) as f32).collect()
    }

    fn infer(&self, context: &[f32], rng: &mut dyn RngCore) -> Vec<f32> {
        let x = context_rows(&self.encoder, context);
        let (mean, var) = product_of_gaussians(self.encoder.forward(x), 1);
        host(mean).iter().zip(host(var)).map(|(&m, v)| m + v.sqrt() * normal(rng) as f32).collect()
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance
mod tests {
    use super::*;
    use burn::tensor::{DType, TensorData};

    fn t2(v: &[f64], rows: usize, cols: usize) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [rows, cols]), (&Device::flex(), DType::F64))
    }

    fn vals<const D: usize>(x: Tensor<D>) -> Vec<f64> {
        x.into_data().convert::<f64>().try_into_vec::<f64>().unwrap()
    }

    #[test]
    fn every_number_of_the_pearl_section_has_a_rule() {
        crate::validate::tests::every_number_has_a_rule(&PearlConfig::default(), 2);
        let e = PearlConfig { prior_std: 0.0, ..PearlConfig::default() }.validate().unwrap_err();
        assert_eq!(e.key, "pearl.prior_std");
    }

    #[test]
    fn product_of_gaussians_matches_hand_values() {
        // One task, two transitions, L = 1: (μ, softplus⁻¹ σ²) chosen so σ² = 1 and σ² = 3.
        let inv = |v: f64| (v.exp() - 1.0).ln();
        let (m, v) = product_of_gaussians(t2(&[2.0, inv(1.0), -1.0, inv(3.0)], 2, 2), 1);
        let post_var = 1.0 / (1.0 + 1.0 / 3.0);
        assert!((vals(v)[0] - post_var).abs() < 1e-12);
        assert!((vals(m)[0] - post_var * (2.0 / 1.0 - 1.0 / 3.0)).abs() < 1e-12);
    }

    #[test]
    fn kl_matches_the_closed_form() {
        let kl = vals(kl_to_prior(t2(&[0.5, -1.0], 1, 2), t2(&[0.25, 2.0], 1, 2), 1.0))[0];
        let term = |m: f64, v: f64| 0.5 * (v + m * m - 1.0 - v.ln());
        assert!((kl - (term(0.5, 0.25) + term(-1.0, 2.0))).abs() < 1e-12);
        // Against N(0, 2²): ½(σ²/4 + μ²/4 − 1 + ln(4/σ²)).
        let wide = vals(kl_to_prior(t2(&[0.5, -1.0], 1, 2), t2(&[0.25, 2.0], 1, 2), 2.0))[0];
        let term = |m: f64, v: f64| 0.5 * (v / 4.0 + m * m / 4.0 - 1.0 + (4.0 / v).ln());
        assert!((wide - (term(0.5, 0.25) + term(-1.0, 2.0))).abs() < 1e-12);
    }
}
