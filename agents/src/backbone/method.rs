//! The method interface the backbone trains (docs/extending.md §A new method): what a method adds — its
//! training-time representation and encoder losses, its pre-training, its test-time inference —
//! and the registry entry that names and builds it. The backbone owns this interface, so the
//! methods (`crate::methods`) depend on the backbone and never the reverse.

use std::path::Path;

use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Gradients, Tensor};
use rand::RngCore;
use serde::{Deserialize, Serialize};

use omrl_sim::seeding::StreamRng;

use super::pretrain::{PretrainError, Pretraining};
use super::{BeliefFilter, CheckpointError, ContextLayout, MetaConfig, SectionSpec, TaskBuffer};
use crate::validate::InvalidValue;

/// The training-time task representation of a meta-batch (docs/backbone.md §3.3 step 2).
#[derive(Debug, Clone)]
pub struct Encoded {
    /// Per-transition encoder outputs `[T·N, ·]` (with gradient); the first L columns are
    /// what `Z mean train` logs.
    pub embeddings: Tensor<2>,
    /// One z per task `[T, L]` (with gradient).
    pub z: Tensor<2>,
    /// The per-task Gaussian posterior `(mean, variance)`, `[T, L]` each, for probabilistic
    /// encoders (docs/extending.md §A new method).
    pub posterior: Option<(Tensor<2>, Tensor<2>)>,
}

/// A method's encoder loss for one step and the values it logs (docs/backbone.md §3.3 steps
/// 7–10, docs/protocols.md §4.6).
#[derive(Debug, Default)]
pub struct EncoderLoss {
    /// The loss whose gradient the encoder steps on, if any.
    pub loss: Option<Tensor<1>>,
    /// The step's values by [`LoggedLoss::key`], when stats were asked for; a declared key
    /// without a value is logged as absent (switched off).
    pub logged: Vec<(&'static str, f64)>,
}

impl EncoderLoss {
    /// Adds `term` to the loss (after the terms added before it) and, when `want_stats`, logs its
    /// value under `key`.
    pub fn add_term(&mut self, key: &'static str, term: Tensor<1>, want_stats: bool) {
        if want_stats {
            self.logged.push((key, crate::nn::scalar(term.clone().inner())));
        }
        self.loss = Some(match self.loss.take() {
            Some(l) => l.add(term),
            None => term,
        });
    }
}

/// A quantity a method logs every evaluated iteration (docs/extending.md §A new method): its key
/// in the records' JSON and its `progress.csv` column (the reference's name where it has one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoggedLoss {
    /// JSON key, e.g. `club_loss`.
    pub key: &'static str,
    /// `progress.csv` column, e.g. `Club Loss`.
    pub column: &'static str,
}

/// Test-time z inference (docs/backbone.md §3.2 `infer_posterior`, docs/protocols.md §4.1 `clear_z`), detached from training.
pub trait TaskInference: Send + Sync {
    /// The z used before any context (`clear_z`): zeros for deterministic encoders, a sample of
    /// the prior from `rng` for probabilistic ones.
    fn prior(&self, rng: &mut dyn RngCore) -> Vec<f32>;

    /// The posterior z from context rows `[n ≥ 1, D]`, row-major; probabilistic encoders sample
    /// it with `rng`.
    fn infer(&self, context: &[f32], rng: &mut dyn RngCore) -> Vec<f32>;

    /// Whether [`Self::prior`] and [`Self::infer`] draw z at random, so that the protocols redraw
    /// it after every trajectory ([`crate::protocol::MetaPolicy::samples_z`]); `false` by default.
    fn samples_z(&self) -> bool {
        false
    }

    /// The step-by-step belief, for methods whose z follows every transition (BOReL); `None` by
    /// default.
    fn belief_filter(&self) -> Option<&dyn BeliefFilter> {
        None
    }
}

/// What a method adds to the backbone during training (docs/extending.md §A new method).
pub trait Method: Send {
    /// Trains the method's networks that come before meta-training (CORRO's CVAE and encoder,
    /// BOReL's VAE) on the train tasks' buffers, every draw from `rng`, recording each stage's
    /// summary in `pretraining` and saving through it where a save is due (docs/robustness.md
    /// §Interruption). When `pretraining` resumes a save, the method's networks and `rng` are
    /// already restored: the method skips the finished stages and continues the one under way
    /// from [`Pretraining::begin`]. The default has no pre-training.
    fn pretrain(
        &mut self,
        _train: &[TaskBuffer],
        _rng: &mut StreamRng,
        _pretraining: &mut Pretraining<'_>,
    ) -> Result<(), PretrainError> {
        Ok(())
    }

    /// Where the backbone's z comes from during training: a task-level z from a context (every
    /// method but BOReL) or a belief per transition (BOReL, docs/extending.md §A new method).
    fn representation(&mut self) -> Representation<'_>;

    /// Width of the z the backbone's networks see next to the state: `latent_size` for task-level
    /// encoders, BOReL's `2·latent_size` (`[μ, log σ²]`).
    fn z_width(&self, cfg: &MetaConfig) -> usize {
        cfg.latent_size
    }

    /// The encoder for the test protocols (a plain-device copy).
    fn inference(&self) -> Box<dyn TaskInference>;

    /// Writes the method's networks into `dir`.
    fn save(&self, dir: &Path) -> Result<(), CheckpointError>;

    /// Replaces the method's networks by those saved in `dir`.
    fn load(&mut self, dir: &Path) -> Result<(), CheckpointError>;
}

/// A method's training-time task representation (docs/extending.md §A new method), borrowed from it.
pub enum Representation<'a> {
    /// One z per task, from a context of independent transitions (docs/backbone.md §3.3 step 2), broadcast to the
    /// task's SAC rows; the encoder has its own losses and Adam step.
    Task(&'a mut dyn TaskEncoder),
    /// One z per SAC row and one per next state, from a frozen belief over the row's trajectory
    /// (BOReL's hyper-states `s⁺ = [s, z_t]`, `s'⁺ = [s', z_{t+1}]`); no encoder loss and no
    /// context sampling in meta-training.
    Transition(&'a mut dyn TransitionBeliefs),
}

/// A task-level context encoder and its objective (docs/backbone.md §3.3 steps 2, 7–11).
pub trait TaskEncoder: Send {
    /// docs/backbone.md §3.3 step 2: the task representation of a context `[T·N, D]` of `tasks` tasks;
    /// probabilistic encoders draw their reparameterisation noise from `rng`.
    fn encode(&self, context: Tensor<2>, tasks: usize, rng: &mut dyn RngCore) -> Encoded;

    /// docs/backbone.md §3.3 steps 7–10: trains the method's auxiliary networks (one optimiser state per
    /// parameter in `optim`) and returns the encoder loss. `task_ids` are the meta-batch's task
    /// indices, `context` its rows.
    fn encoder_loss(
        &mut self,
        encoded: &Encoded,
        context: &Tensor<2>,
        task_ids: &[usize],
        optim: &mut ModuleOptimizer,
        want_stats: bool,
    ) -> EncoderLoss;

    /// docs/backbone.md §3.3 step 11: the encoder's Adam step on the gradients of the joint backward.
    fn step_encoder(&mut self, grads: &mut Gradients, optim: &mut ModuleOptimizer);
}

/// Per-transition beliefs of the train tasks' rows (BOReL, docs/extending.md §A new method), fixed during
/// meta-training.
pub trait TransitionBeliefs: Send {
    /// The belief before and after each of `rows` (task-major, `rows.len() / task_ids.len()` per
    /// task, indices into `train[task_ids[k]]`): two row-major `[rows, z_width]` blocks, `z_t`
    /// (the prior at a sequence's first row) and `z_{t+1}` (after the row's own transition).
    fn beliefs(&mut self, train: &[TaskBuffer], task_ids: &[usize], rows: &[usize]) -> (Vec<f32>, Vec<f32>);
}

/// A registered method: its name, what it is, and how it is built.
#[derive(Clone, Copy)]
pub struct MethodSpec {
    /// Registry name (`omrl train --method NAME`).
    pub name: &'static str,
    /// The method whose numbers in the CSRO paper this one is compared with: its own name, or,
    /// for a variant when the paper does not say which variant it ran, the method's (`corro-rr`
    /// is held to CORRO's, docs/corro.md).
    pub paper_name: &'static str,
    /// One line for `omrl methods`.
    pub description: &'static str,
    /// Where it is specified.
    pub section: &'static str,
    /// The protocol its paper evaluates it with (Np for CSRO, the online prior protocol for the
    /// baselines; every method runs under every protocol).
    pub default_protocol: Protocol,
    /// Whether it has a pre-training stage ([`Method::pretrain`] returns stages): a sweep gives
    /// such runs a pre-training unit of their own, checkpointed before meta-training.
    pub pretrains: bool,
    /// The config sections it reads (its own hyperparameters, [`super::MethodConfig`]); a run of
    /// it keeps only these ([`MethodSpec::configured`]).
    pub sections: &'static [SectionSpec],
    /// What it logs per step beyond the backbone's losses, in column order; each
    /// [`EncoderLoss::logged`] key must be one of these.
    pub logs: &'static [LoggedLoss],
    /// Sets the method's switches on a config that has its sections (so `run.json` shows what
    /// really ran).
    pub configure: fn(&mut MetaConfig),
    /// Builds the method's networks for `layout`, drawing weights from `rng`.
    pub build: fn(&MetaConfig, &ContextLayout, &mut dyn RngCore, &Device) -> Box<dyn Method>,
}

impl MethodSpec {
    /// `cfg` as a run of this method: exactly its sections, completed and validated
    /// ([`MetaConfig::keep_sections`]), then its switches ([`MethodSpec::configure`]).
    pub fn configured(&self, cfg: &MetaConfig) -> Result<MetaConfig, InvalidValue> {
        let mut c = cfg.keep_sections(self.sections)?;
        (self.configure)(&mut c);
        Ok(c)
    }
}

impl std::fmt::Debug for MethodSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MethodSpec").field("name", &self.name).finish_non_exhaustive()
    }
}

/// The three meta-test protocols of the reference (docs/protocols.md), by name: what a
/// method's paper scores it with ([`MethodSpec::default_protocol`]). The protocols module
/// implements them (`Protocol::collector`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// Context from the task's offline data (docs/protocols.md §4.4).
    Offline,
    /// Context from the reported trajectories themselves (docs/protocols.md §4.2).
    Online,
    /// Context from separate random-then-policy exploration episodes (docs/protocols.md §4.3).
    Np,
}
