//! CSRO (Context Shift Reduction for OMRL, NeurIPS 2023; docs/backbone.md §3): a tanh-MLP
//! transition encoder whose mean over the context is z, trained by λ·minMI (a CLUB upper bound
//! on I(z; s, a) with the variational net q_ψ) plus 10·DML (FOCAL's distance metric), with no
//! Bellman gradient; evaluated with the non-prior (Np) context collection (docs/protocols.md §4.3).
//!
//! The same method with switches off is the paper's ablation "w/o minMI" and FOCAL
//! (`use_club = false`), and with the Bellman gradient instead of both losses the deterministic
//! OffPearl of ERTRL (docs/methods.md §0).

pub mod config;
pub mod losses;

use std::path::Path;

use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use rand::RngCore;

use self::losses::{club_moments, club_nll, dml, min_mi};
pub use self::config::{ClubVariance, CsroConfig, DmlAveraging, encoder_switches};
use super::{
    Encoded, EncoderLoss, Gradients, Method, MethodSpec, Representation, TaskEncoder, TaskInference,
    context_rows,
};
use crate::backbone::{CheckpointError, ContextLayout, MetaConfig, load_module, save_module};
use crate::backbone::{LoggedLoss, Protocol, SectionSpec};
use crate::nn::{Activation, Mlp, MlpConfig, MlpInit, host, l2_normalise, scalar};

/// The sections every CSRO-family method reads: CSRO's own.
pub const SECTIONS: &[SectionSpec] = &[SectionSpec::of::<CsroConfig>()];

/// What every CSRO-family method logs (the reference's `progress.csv` columns); each is absent
/// while its term is switched off.
pub const LOGS: &[LoggedLoss] = &[
    LoggedLoss { key: "club_model_loss", column: "Club model Loss" },
    LoggedLoss { key: "club_loss", column: "Club Loss" },
    LoggedLoss { key: "z_loss", column: "Z Loss" },
];

/// CSRO as the paper runs it: minMI + DML, Np at test time.
pub const SPEC: MethodSpec = MethodSpec {
    name: "csro",
    paper_name: "csro",
    description: "CSRO: mean tanh encoder trained by λ·minMI (CLUB) + 10·DML; Np context collection",
    section: "docs/backbone.md §3.3, docs/protocols.md §4.3",
    default_protocol: Protocol::Np,
    pretrains: false,
    sections: SECTIONS,
    logs: LOGS,
    configure: |cfg| encoder_switches(cfg, true, true, false),
    build,
};

/// The paper's ablation "CSRO w/o minMI" (Figure 6): DML only, still evaluated with Np. Its
/// training is exactly FOCAL's (their `ci` snapshots are equal); the two differ in the protocol
/// their papers score them with, and every protocol runs on every method.
pub const NO_MINMI: MethodSpec = MethodSpec {
    name: "csro-no-minmi",
    paper_name: "csro-no-minmi",
    description: "CSRO without the minMI term (ablation, paper Figure 6): DML only; Np context collection",
    section: "the paper's Figure 6; docs/backbone.md §3.6",
    default_protocol: Protocol::Np,
    pretrains: false,
    sections: SECTIONS,
    logs: LOGS,
    configure: |cfg| encoder_switches(cfg, false, true, false),
    build,
};

/// Builds CSRO's encoder and CLUB network (weights from `rng`: encoder, then q_ψ).
pub fn build(
    cfg: &MetaConfig,
    layout: &ContextLayout,
    rng: &mut dyn RngCore,
    device: &Device,
) -> Box<dyn Method> {
    Box::new(Csro::new(cfg, layout, rng, device))
}

/// CSRO's networks: the encoder φ and q_ψ (docs/backbone.md §3.2).
#[derive(Module, Debug)]
pub struct CsroNets {
    /// Context encoder φ: one transition → L, tanh output.
    pub encoder: Mlp,
    /// CLUB network q_ψ: `[s, a]` → 2L.
    pub club: Mlp,
}

/// CSRO's encoder side on the backbone.
#[derive(Debug)]
pub struct Csro {
    nets: CsroNets,
    objective: CsroConfig,
    latent: usize,
    sa_width: usize,
    context_lr: f64,
}

const NETS_FILE: &str = "csro.bpk";

impl Csro {
    /// Fresh networks with rlkit's init (docs/backbone.md §3.2).
    pub fn new(cfg: &MetaConfig, layout: &ContextLayout, mut rng: &mut dyn RngCore, device: &Device) -> Self {
        let l = cfg.latent_size;
        let hidden = vec![cfg.encoder_size; cfg.hidden_layers];
        let encoder = MlpConfig::new(layout.width(), &hidden, l).with_output_activation(Activation::Tanh);
        let sa = layout.obs_dim + layout.action_dim;
        let nets = CsroNets {
            encoder: encoder.init(MlpInit::RLKIT, &mut rng, device),
            club: MlpConfig::new(sa, &hidden, 2 * l).init(MlpInit::RLKIT, &mut rng, device),
        };
        Self { nets, objective: cfg.section::<CsroConfig>(), latent: l, sa_width: sa, context_lr: cfg.context_lr }
    }
}

impl TaskEncoder for Csro {
    fn encode(&self, context: Tensor<2>, tasks: usize, _rng: &mut dyn RngCore) -> Encoded {
        let embeddings = self.nets.encoder.forward(context);
        Encoded { z: task_means(embeddings.clone(), tasks), embeddings, posterior: None }
    }

    fn encoder_loss(
        &mut self,
        encoded: &Encoded,
        context: &Tensor<2>,
        task_ids: &[usize],
        optim: &mut ModuleOptimizer,
        want_stats: bool,
    ) -> EncoderLoss {
        let o = &self.objective;
        let mut out = EncoderLoss::default();
        let sa = context.clone().narrow(1, 0, self.sa_width);
        if o.use_club {
            // 7. q_ψ step on its NLL of the detached embeddings.
            let (m, v) = club_moments(self.nets.club.forward(sa.clone()), o.club_variance);
            let nll =
                club_nll(encoded.embeddings.clone().detach(), m, v).mul_scalar(o.club_model_loss_weight);
            if want_stats {
                out.logged.push(("club_model_loss", scalar(nll.clone().inner())));
            }
            let grads = GradientsParams::from_grads(nll.backward(), &self.nets.club);
            self.nets.club = optim.step(self.context_lr, self.nets.club.clone(), grads);
            // 9. λ·minMI with the updated q_ψ as constants.
            let (m, v) = club_moments(self.nets.club.valid().forward(sa.inner()), o.club_variance);
            let term = min_mi(
                encoded.embeddings.clone(),
                Tensor::from_inner(m),
                Tensor::from_inner(v),
                task_ids.len(),
            )
            .mul_scalar(o.club_loss_weight);
            out.add_term("club_loss", term, want_stats);
        }
        if o.use_dml {
            // 10. 10·DML on the per-task means.
            let term = dml(encoded.z.clone(), task_ids, o.dml_averaging).mul_scalar(o.z_loss_weight);
            out.add_term("z_loss", term, want_stats);
        }
        out
    }

    fn step_encoder(&mut self, grads: &mut Gradients, optim: &mut ModuleOptimizer) {
        let g = GradientsParams::from_module(grads, &self.nets.encoder);
        self.nets.encoder = optim.step(self.context_lr, self.nets.encoder.clone(), g);
    }
}

impl Method for Csro {
    fn representation(&mut self) -> Representation<'_> {
        Representation::Task(self)
    }

    fn inference(&self) -> Box<dyn TaskInference> {
        Box::new(MeanEncoder::new(self.nets.encoder.valid(), self.latent, false))
    }

    fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        save_module(&self.nets, &dir.join(NETS_FILE))
    }

    fn load(&mut self, dir: &Path) -> Result<(), CheckpointError> {
        load_module(&mut self.nets, &dir.join(NETS_FILE))
    }
}

/// The mean of each task's rows of `[T·N, L]` task-major embeddings: z `[T, L]` (docs/backbone.md §3.3 step 2).
pub fn task_means(embeddings: Tensor<2>, tasks: usize) -> Tensor<2> {
    let [rows, l] = embeddings.dims();
    embeddings.reshape([tasks, rows / tasks, l]).mean_dim(1).reshape([tasks, l])
}

/// z = mean of the encoder's outputs over the context (docs/backbone.md §3.2 `infer_posterior`), each output
/// first scaled to unit length for encoders trained that way (CORRO, docs/methods.md §3.5).
#[derive(Debug, Clone)]
pub struct MeanEncoder {
    encoder: Mlp,
    latent: usize,
    unit_rows: bool,
}

impl MeanEncoder {
    /// Inference with `encoder` (plain device) of `latent`-wide outputs, L2-normalised per row
    /// when `unit_rows`.
    pub fn new(encoder: Mlp, latent: usize, unit_rows: bool) -> Self {
        Self { encoder, latent, unit_rows }
    }
}

impl TaskInference for MeanEncoder {
    fn prior(&self, _rng: &mut dyn RngCore) -> Vec<f32> {
        vec![0.0; self.latent]
    }

    fn infer(&self, context: &[f32], _rng: &mut dyn RngCore) -> Vec<f32> {
        let x = context_rows(&self.encoder, context);
        let e = self.encoder.forward(x);
        let e = if self.unit_rows { l2_normalise(e) } else { e };
        let z = host(e.mean_dim(0));
        debug_assert_eq!(z.len(), self.latent);
        z
    }
}
