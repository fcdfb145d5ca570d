//! UNICORN (arXiv 2402.02429) on the CSRO backbone (docs/methods.md §10): a transition
//! encoder over `(s, a, r, s')` whose z is the mean of `tanh(e + σ·ε)` over the context (the
//! authors' stochastic encoder; CSRO's deterministic one as an option), trained with no Bellman
//! gradient by
//! - UNICORN-SS (`unicorn`, the authors' code): `β·DML + L_recon`, where DML is CSRO's
//!   distance-metric term and L_recon the negative log-likelihood of two Gaussian heads that
//!   decode `Δs = s' − s` and r from `[z, s, a]` over the context's own transitions;
//! - UNICORN-SUP (`unicorn-sup`, the paper only): the cross-entropy of a classifier of the
//!   train-task id from z, in place of both terms.
//!
//! The decoder (or the classifier) trains with the encoder: its loss joins the encoder loss, and
//! [`TaskEncoder::step_encoder`] steps the encoder and it together at `context_lr`, as the
//! authors' one Adam does. BRAC is the backbone's; the authors' RL differs (docs/methods.md
//! §10.4). Evaluated with the offline context protocol, as the authors evaluate.

pub mod config;
pub mod losses;

use std::path::Path;

use burn::module::{Module, Param};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use rand::RngCore;

pub use self::config::{UnicornConfig, UnicornObjective};
use self::losses::{cross_entropy, encoder_std, head_loss, noisy_tanh};
use super::csro::losses::dml;
use super::csro::{DmlAveraging, MeanEncoder, task_means};
use super::{
    Encoded, EncoderLoss, Gradients, Method, MethodSpec, Representation, TaskEncoder, TaskInference,
    context_rows,
};
use crate::backbone::{
    CheckpointError, ContextLayout, LoggedLoss, MetaConfig, Protocol, SectionSpec, load_module, save_module,
};
use crate::nn::{Activation, Mlp, MlpConfig, MlpInit, host, init, normal_noise};

/// The sections both variants read: UNICORN's own.
const SECTIONS: &[SectionSpec] = &[SectionSpec::of::<UnicornConfig>()];

/// UNICORN-SS, the authors' code.
pub const SPEC: MethodSpec = MethodSpec {
    name: "unicorn",
    paper_name: "unicorn",
    description: "UNICORN-SS: (s,a,r,s') stochastic tanh encoder trained by β·DML + Gaussian reconstruction of (Δs, r) from [z, s, a]; offline context protocol",
    section: "docs/methods.md §10.2",
    default_protocol: Protocol::Offline,
    pretrains: false,
    sections: SECTIONS,
    logs: &[
        LoggedLoss { key: "z_loss", column: "Z Loss" },
        LoggedLoss { key: "dynamics_loss", column: "Dynamics Loss" },
        LoggedLoss { key: "reward_loss", column: "Reward Loss" },
    ],
    configure: |cfg| configure(cfg, UnicornObjective::SelfSupervised),
    build,
};

/// UNICORN-SUP, which only the paper describes.
pub const SUP: MethodSpec = MethodSpec {
    name: "unicorn-sup",
    paper_name: "unicorn-sup",
    description: "UNICORN-SUP (paper only, not in the authors' code): UNICORN's encoder trained by the cross-entropy of a train-task classifier on z; offline context protocol",
    section: "docs/methods.md §10.3",
    default_protocol: Protocol::Offline,
    pretrains: false,
    sections: SECTIONS,
    logs: &[LoggedLoss { key: "task_loss", column: "Task Loss" }],
    configure: |cfg| configure(cfg, UnicornObjective::Supervised),
    build,
};

/// UNICORN's switches: its objective, no Bellman gradient, `(s, a, r, s')` contexts on every
/// family (the decoder's targets need s', docs/methods.md §10.2).
fn configure(cfg: &mut MetaConfig, objective: UnicornObjective) {
    cfg.edit(|c: &mut UnicornConfig| c.objective = objective);
    cfg.allow_backward_z = false;
    cfg.use_next_obs_in_context = true;
}

/// A Gaussian MLP head of mbrl-lib's kind (docs/methods.md §10.2): `in → H → H → (μ, raw log σ²)`
/// with ReLU, and learned log-variance bounds `[1, k]`.
#[derive(Module, Debug)]
pub struct GaussianHead {
    /// The network, `2k` outputs: μ then the raw log-variance.
    pub net: Mlp,
    /// Lower log-variance bound (starts at −10).
    pub min_logvar: Param<Tensor<2>>,
    /// Upper log-variance bound (starts at 0.5).
    pub max_logvar: Param<Tensor<2>>,
}

impl GaussianHead {
    /// A head of `k` outputs on `input` features, weights then bounds drawn from `rng`.
    fn new(input: usize, hidden: usize, k: usize, rng: &mut dyn RngCore, device: &Device) -> Self {
        let mut rng = rng;
        let net =
            MlpConfig::new(input, &[hidden, hidden], 2 * k).init(MlpInit::TruncatedNormal, &mut rng, device);
        Self {
            net,
            min_logvar: init::param(vec![-10.0; k], [1, k], &mut rng, device),
            max_logvar: init::param(vec![0.5; k], [1, k], &mut rng, device),
        }
    }

    /// [`head_loss`] of the head on `input` against `target` `[n, k]`.
    fn loss(&self, input: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
        let k = target.dims()[1];
        let out = self.net.forward(input);
        head_loss(
            out.clone().narrow(1, 0, k),
            out.narrow(1, k, k),
            target,
            self.min_logvar.val(),
            self.max_logvar.val(),
        )
    }
}

/// UNICORN-SS's decoder (the authors' `FOCALDecoder`): a dynamics head for `Δs` and a reward
/// head for r, both on `[z, s, a]`.
#[derive(Module, Debug)]
pub struct Decoder {
    /// `Δs = s' − s`, O outputs.
    pub dynamics: GaussianHead,
    /// r, one output.
    pub reward: GaussianHead,
}

impl Decoder {
    /// The two heads' losses on a context `[T·N, D]` of `[s, a, r, s']` rows (task-major) with
    /// its tasks' z `[T, L]`, each z repeated over its own task's rows.
    fn losses(&self, z: Tensor<2>, context: &Tensor<2>, layout: &ContextLayout) -> (Tensor<1>, Tensor<1>) {
        let (o, a) = (layout.obs_dim, layout.action_dim);
        let [rows, _] = context.dims();
        let [tasks, l] = z.dims();
        let z_rows = z.unsqueeze_dim::<3>(1).repeat_dim(1, rows / tasks).reshape([rows, l]);
        let input = Tensor::cat(vec![z_rows, context.clone().narrow(1, 0, o + a)], 1);
        let delta = context.clone().narrow(1, o + a + 1, o).sub(context.clone().narrow(1, 0, o));
        let reward = context.clone().narrow(1, o + a, 1);
        (self.dynamics.loss(input.clone(), delta), self.reward.loss(input, reward))
    }
}

/// UNICORN's networks, all stepped together by the encoder's optimiser.
#[derive(Module, Debug)]
pub struct UnicornNets {
    /// Context encoder φ: one transition → L (a tanh output for the deterministic encoder).
    pub encoder: Mlp,
    /// The stochastic encoder's learned log-variance `[L]` (starts at 0).
    pub logvar: Option<Param<Tensor<1>>>,
    /// UNICORN-SS's decoder.
    pub decoder: Option<Decoder>,
    /// UNICORN-SUP's classifier `z → H → H → sup_classes`.
    pub classifier: Option<Mlp>,
}

/// UNICORN's encoder side on the backbone.
#[derive(Debug)]
pub struct Unicorn {
    nets: UnicornNets,
    objective: UnicornConfig,
    layout: ContextLayout,
    latent: usize,
    context_lr: f64,
}

const NETS_FILE: &str = "unicorn.bpk";

/// Builds UNICORN's networks, weights from `rng` in order: the encoder (CSRO's size and init),
/// the log-variance (stochastic encoder only), then the decoder's dynamics and reward heads
/// (SS) or the classifier (SUP).
pub fn build(
    cfg: &MetaConfig,
    layout: &ContextLayout,
    mut rng: &mut dyn RngCore,
    device: &Device,
) -> Box<dyn Method> {
    assert!(layout.with_next_obs, "UNICORN's contexts carry s'");
    let o = cfg.section::<UnicornConfig>();
    let l = cfg.latent_size;
    let hidden = vec![cfg.encoder_size; cfg.hidden_layers];
    let output = if o.stochastic { Activation::Identity } else { Activation::Tanh };
    let encoder = MlpConfig::new(layout.width(), &hidden, l).with_output_activation(output).init(
        MlpInit::RLKIT,
        &mut rng,
        device,
    );
    let logvar = o.stochastic.then(|| init::param(vec![0.0; l], [l], &mut rng, device));
    let h = o.decoder_hidden;
    let (decoder, classifier) = match o.objective {
        UnicornObjective::SelfSupervised => {
            let input = l + layout.obs_dim + layout.action_dim;
            let dynamics = GaussianHead::new(input, h, layout.obs_dim, rng, device);
            (Some(Decoder { dynamics, reward: GaussianHead::new(input, h, 1, rng, device) }), None)
        }
        UnicornObjective::Supervised => {
            let classifier = MlpConfig::new(l, &[h, h], o.sup_classes).init(MlpInit::RLKIT, &mut rng, device);
            (None, Some(classifier))
        }
    };
    Box::new(Unicorn {
        nets: UnicornNets { encoder, logvar, decoder, classifier },
        objective: o,
        layout: *layout,
        latent: l,
        context_lr: cfg.context_lr,
    })
}

impl TaskEncoder for Unicorn {
    fn encode(&self, context: Tensor<2>, tasks: usize, rng: &mut dyn RngCore) -> Encoded {
        let e = self.nets.encoder.forward(context);
        let embeddings = match &self.nets.logvar {
            Some(logvar) => {
                let [rows, l] = e.dims();
                let eps = normal_noise(rows, l, &mut &mut *rng, &e.device());
                noisy_tanh(e, encoder_std(logvar.val()), eps)
            }
            None => e,
        };
        Encoded { z: task_means(embeddings.clone(), tasks), embeddings, posterior: None }
    }

    fn encoder_loss(
        &mut self,
        encoded: &Encoded,
        context: &Tensor<2>,
        task_ids: &[usize],
        _optim: &mut ModuleOptimizer,
        want_stats: bool,
    ) -> EncoderLoss {
        let mut out = EncoderLoss::default();
        if let Some(decoder) = &self.nets.decoder {
            let term =
                dml(encoded.z.clone(), task_ids, DmlAveraging::Separate).mul_scalar(self.objective.beta);
            out.add_term("z_loss", term, want_stats);
            let (dynamics, reward) = decoder.losses(encoded.z.clone(), context, &self.layout);
            out.add_term("dynamics_loss", dynamics, want_stats);
            out.add_term("reward_loss", reward, want_stats);
        }
        if let Some(classifier) = &self.nets.classifier {
            let logits = classifier.forward(encoded.z.clone());
            out.add_term("task_loss", cross_entropy(logits, task_ids), want_stats);
        }
        out
    }

    /// The encoder, its log-variance and the decoder (or classifier) step together.
    fn step_encoder(&mut self, grads: &mut Gradients, optim: &mut ModuleOptimizer) {
        let g = GradientsParams::from_module(grads, &self.nets);
        self.nets = optim.step(self.context_lr, self.nets.clone(), g);
    }
}

impl Method for Unicorn {
    fn representation(&mut self) -> Representation<'_> {
        Representation::Task(self)
    }

    fn inference(&self) -> Box<dyn TaskInference> {
        let encoder = self.nets.encoder.valid();
        match &self.nets.logvar {
            Some(logvar) => Box::new(NoisyMeanEncoder {
                encoder,
                std: encoder_std(logvar.val().inner()),
                latent: self.latent,
            }),
            None => Box::new(MeanEncoder::new(encoder, self.latent, false)),
        }
    }

    fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        save_module(&self.nets, &dir.join(NETS_FILE))
    }

    fn load(&mut self, dir: &Path) -> Result<(), CheckpointError> {
        load_module(&mut self.nets, &dir.join(NETS_FILE))
    }
}

/// Test-time z of the stochastic encoder: the mean of `tanh(e + σ·ε)` over the context with
/// fresh noise at every inference (the authors sample z at test time too); the prior z is 0.
#[derive(Debug, Clone)]
pub struct NoisyMeanEncoder {
    encoder: Mlp,
    /// σ `[1, L]`.
    std: Tensor<2>,
    latent: usize,
}

impl TaskInference for NoisyMeanEncoder {
    fn prior(&self, _rng: &mut dyn RngCore) -> Vec<f32> {
        vec![0.0; self.latent]
    }

    fn infer(&self, context: &[f32], rng: &mut dyn RngCore) -> Vec<f32> {
        let e = self.encoder.forward(context_rows(&self.encoder, context));
        let [n, l] = e.dims();
        let eps = normal_noise(n, l, &mut &mut *rng, &e.device());
        host(noisy_tanh(e, self.std.clone(), eps).mean_dim(0))
    }

    fn samples_z(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests;
