//! BOReL (Dorfman et al., NeurIPS 2021; VariBAD offline) without reward relabelling, on the CSRO
//! backbone (docs/methods.md §4.4): a recurrent VAE belief over `(a, s', r)` is pre-trained on
//! contiguous sequences of the train tasks and frozen; meta-training then runs the backbone on
//! hyper-states `s⁺_t = [s_t, μ_t, log σ²_t]` and `s'⁺_t = [s_{t+1}, μ_{t+1}, log σ²_{t+1}]`, one
//! belief per transition, with no encoder loss and no gradient into the VAE. At test time the
//! belief starts from the learned prior head and follows every transition of the run
//! ([`BeliefFilter`]); no posterior threshold applies.
//!
//! Choices (docs/methods.md §4.4, each flagged):
//! - Sequences are two consecutive same-checkpoint trajectories of a task with the GRU state
//!   carried across the join (`borel.sequence_episodes = 2`, closest to BOReL's two episodes of
//!   one behaviour policy), or single trajectories (`= 1`). A leftover trajectory forms its own.
//! - The reward decoder reads `[z, emb(s'), emb(a), emb(s)]` (the cheetah setting) on every
//!   family; hopper and walker add the state decoder (`borel.decode_state`).
//! - Each train row's belief comes from the one sequence that holds it: computed once from the
//!   frozen VAE (BOReL's cached `transform_mdp_to_bamdp_rollouts`), the first time meta-training
//!   asks for it, so a learner serves one train set.
//! - The offline protocol feeds contiguous offline trajectories through the GRU; i.i.d. rows are
//!   meaningless for a recurrent belief. IDAQ's collector holds each trajectory's z fixed.

pub mod config;
pub mod vae;

use std::path::Path;

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::tensor::Device;
use omrl_sim::seeding::StreamRng;
use rand::RngCore;
use rand::seq::SliceRandom;

use self::vae::{BeliefEncoder, BeliefVae, SequenceBatch};
use super::{
    Method, MethodSpec, PretrainError, PretrainStage, Pretraining, Representation, TaskInference,
    TransitionBeliefs,
};
pub use self::config::BorelConfig;
use crate::backbone::{BeliefFilter, Protocol};
use crate::backbone::{
    CheckpointError, ContextLayout, MetaConfig, SectionSpec, TaskBuffer, adam, load_module, save_module,
};
use crate::nn::{f32_tensor, host, scalar};

/// BOReL without reward relabelling.
pub const SPEC: MethodSpec = MethodSpec {
    name: "borel",
    paper_name: "borel",
    description: "BOReL (no reward relabelling): GRU belief VAE pre-trained on contiguous sequences, frozen; per-step belief; online protocol",
    section: "docs/methods.md §4.4",
    default_protocol: Protocol::Online,
    pretrains: true,
    sections: &[SectionSpec::of::<BorelConfig>()],
    logs: &[],
    configure,
    build,
};

/// BOReL's switches: no Bellman gradient into the encoder, and context rows `[s, a, r, s']` (its
/// belief reads `(a, s', r)`, docs/methods.md §8).
fn configure(cfg: &mut MetaConfig) {
    cfg.allow_backward_z = false;
    cfg.use_next_obs_in_context = true;
}

/// Builds the VAE for `layout` (weights from `rng`: encoder, reward decoder, state decoder).
pub fn build(
    cfg: &MetaConfig,
    layout: &ContextLayout,
    mut rng: &mut dyn RngCore,
    device: &Device,
) -> Box<dyn Method> {
    assert!(layout.with_next_obs, "BOReL's contexts carry s'");
    let objective = cfg.section::<BorelConfig>();
    let vae = BeliefVae::new(layout.obs_dim, layout.action_dim, &objective, &mut rng, device);
    Box::new(Borel {
        vae,
        objective,
        layout: *layout,
        device: device.clone(),
        cache: None,
    })
}

/// BOReL's side of the backbone: the VAE and the per-row beliefs of the train set.
#[derive(Debug)]
pub struct Borel {
    vae: BeliefVae,
    objective: BorelConfig,
    layout: ContextLayout,
    device: Device,
    cache: Option<Vec<RowBeliefs>>,
}

/// One train task's beliefs, row-major `[len, 2L]` (`[μ | log σ²]`).
#[derive(Debug, Clone)]
struct RowBeliefs {
    before: Vec<f32>,
    after: Vec<f32>,
}

const VAE_FILE: &str = "borel-vae.bpk";

/// The training sequences of one task: runs of `per_sequence` consecutive trajectories of the
/// same collection group, each as its row indices (docs/methods.md §4.4).
pub fn sequences(buffer: &TaskBuffer, per_sequence: usize) -> Vec<Vec<usize>> {
    let episodes = buffer.episodes();
    let mut out = Vec::new();
    let mut k = 0;
    while k < episodes.len() {
        let group = episodes[k].group;
        let mut rows = Vec::new();
        let mut taken = 0;
        while taken < per_sequence && k < episodes.len() && episodes[k].group == group {
            rows.extend(episodes[k].start..episodes[k].start + episodes[k].len);
            taken += 1;
            k += 1;
        }
        out.push(rows);
    }
    out
}

/// The padded batch of `seqs` (`(task, rows)`), rows zero beyond each sequence's length.
fn batch(train: &[TaskBuffer], seqs: &[(usize, &[usize])]) -> SequenceBatch {
    let t = seqs.iter().map(|(_, r)| r.len()).max().expect("a non-empty batch");
    let (o, a) = (train[0].obs_dim(), train[0].action_dim());
    let e = seqs.len();
    let mut b = SequenceBatch {
        e,
        t,
        lens: seqs.iter().map(|(_, r)| r.len()).collect(),
        obs: vec![0.0; e * t * o],
        actions: vec![0.0; e * t * a],
        rewards: vec![0.0; e * t],
        next_obs: vec![0.0; e * t * o],
    };
    for (s, &(task, rows)) in seqs.iter().enumerate() {
        let buf = &train[task];
        for (k, &i) in rows.iter().enumerate() {
            let row = s * t + k;
            b.obs[row * o..(row + 1) * o].copy_from_slice(buf.obs(i));
            b.actions[row * a..(row + 1) * a].copy_from_slice(buf.action(i));
            b.rewards[row] = buf.reward(i);
            b.next_obs[row * o..(row + 1) * o].copy_from_slice(buf.next_obs(i));
        }
    }
    b
}

impl Borel {
    /// The epochs of docs/methods.md §4.2's schedule: each epoch shuffles every task's sequences and the task
    /// order, then takes one Adam step per (chunk of `sequences_per_batch` sequences per task,
    /// group of `tasks_per_batch` tasks). Returns the per-step ELBO losses.
    fn train_vae(
        &mut self,
        train: &[TaskBuffer],
        rng: &mut StreamRng,
        pretraining: &mut Pretraining<'_>,
    ) -> Result<Vec<f64>, PretrainError> {
        let o = self.objective.clone();
        let seqs: Vec<Vec<Vec<usize>>> = train.iter().map(|b| sequences(b, o.sequence_episodes)).collect();
        let chunks = seqs.iter().map(Vec::len).max().unwrap_or(0).div_ceil(o.sequences_per_batch);
        let per_epoch = chunks * train.len().div_ceil(o.tasks_per_batch);
        let total = o.epochs * per_epoch;
        let mut optim = adam();
        // The cursor counts epochs: an epoch's shuffles are drawn at its start, so it is saved
        // and resumed whole.
        let mut cursor = pretraining.begin::<()>("vae", &mut optim)?;
        for epoch in cursor.done..o.epochs {
            let mut order: Vec<Vec<usize>> = seqs.iter().map(|s| (0..s.len()).collect()).collect();
            for o in &mut order {
                o.shuffle(rng);
            }
            let mut tasks: Vec<usize> = (0..train.len()).collect();
            tasks.shuffle(rng);
            for c in 0..chunks {
                for group in tasks.chunks(o.tasks_per_batch) {
                    let mut picked: Vec<(usize, &[usize])> = Vec::new();
                    for &task in group {
                        let end = ((c + 1) * o.sequences_per_batch).min(seqs[task].len());
                        for &s in order[task].get(c * o.sequences_per_batch..end).unwrap_or(&[]) {
                            picked.push((task, seqs[task][s].as_slice()));
                        }
                    }
                    if picked.is_empty() {
                        continue;
                    }
                    let elbo = self.vae.elbo(&batch(train, &picked), &o, &mut *rng, &self.device);
                    cursor.losses.push(scalar(elbo.loss.clone().inner()));
                    let grads = GradientsParams::from_grads(elbo.loss.backward(), &self.vae);
                    self.vae = optim.step(o.lr, self.vae.clone(), grads);
                    pretraining.report("vae", cursor.losses.len(), total);
                }
            }
            cursor.done = epoch + 1;
            if pretraining.save_due(cursor.done, 1) {
                pretraining.save("vae", &cursor, &optim, rng, &mut |dir| self.save(dir))?;
            }
        }
        Ok(cursor.losses)
    }

    /// Every train row's belief before and after its transition, from the frozen VAE.
    fn row_beliefs(&self, train: &[TaskBuffer]) -> Vec<RowBeliefs> {
        let encoder = self.vae.encoder.valid();
        let plain = self.device.clone().inner();
        train
            .iter()
            .enumerate()
            .map(|(task, buf)| {
                let seqs = sequences(buf, self.objective.sequence_episodes);
                let picked: Vec<(usize, &[usize])> = seqs.iter().map(|s| (task, s.as_slice())).collect();
                let b = batch(train, &picked);
                let [_, actions, rewards, next_obs] = b.tensors(&plain);
                let (mu, logvar) = encoder.latents(&b, [&actions, &next_obs, &rewards]);
                let (mu, logvar) = (host(mu), host(logvar));
                let (l, steps) = (self.objective.latent, b.t + 1);
                let mut out =
                    RowBeliefs { before: vec![0.0; buf.len() * 2 * l], after: vec![0.0; buf.len() * 2 * l] };
                for (s, rows) in seqs.iter().enumerate() {
                    for (p, &i) in rows.iter().enumerate() {
                        for (dest, step) in [(&mut out.before, p), (&mut out.after, p + 1)] {
                            let at = (s * steps + step) * l;
                            dest[i * 2 * l..i * 2 * l + l].copy_from_slice(&mu[at..at + l]);
                            dest[i * 2 * l + l..(i + 1) * 2 * l].copy_from_slice(&logvar[at..at + l]);
                        }
                    }
                }
                out
            })
            .collect()
    }
}

impl TransitionBeliefs for Borel {
    fn beliefs(&mut self, train: &[TaskBuffer], task_ids: &[usize], rows: &[usize]) -> (Vec<f32>, Vec<f32>) {
        if self.cache.is_none() {
            self.cache = Some(self.row_beliefs(train));
        }
        let cache = self.cache.as_ref().expect("just filled");
        let (w, per_task) = (2 * self.objective.latent, rows.len() / task_ids.len());
        let (mut before, mut after) =
            (Vec::with_capacity(rows.len() * w), Vec::with_capacity(rows.len() * w));
        for (k, &i) in rows.iter().enumerate() {
            let c = &cache[task_ids[k / per_task]];
            before.extend_from_slice(&c.before[i * w..(i + 1) * w]);
            after.extend_from_slice(&c.after[i * w..(i + 1) * w]);
        }
        (before, after)
    }
}

impl Method for Borel {
    fn pretrain(
        &mut self,
        train: &[TaskBuffer],
        rng: &mut StreamRng,
        pretraining: &mut Pretraining<'_>,
    ) -> Result<(), PretrainError> {
        let losses = self.train_vae(train, rng, pretraining)?;
        self.cache = None;
        if !losses.is_empty() {
            pretraining.finish(PretrainStage::of("vae", &losses));
        }
        Ok(())
    }

    fn representation(&mut self) -> Representation<'_> {
        Representation::Transition(self)
    }

    fn z_width(&self, _cfg: &MetaConfig) -> usize {
        2 * self.objective.latent
    }

    fn inference(&self) -> Box<dyn TaskInference> {
        Box::new(BeliefInference { encoder: self.vae.encoder.valid(), layout: self.layout })
    }

    fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        save_module(&self.vae, &dir.join(VAE_FILE))
    }

    fn load(&mut self, dir: &Path) -> Result<(), CheckpointError> {
        self.cache = None;
        load_module(&mut self.vae, &dir.join(VAE_FILE))
    }
}

/// The test-time belief (docs/methods.md §4.4): the GRU state over the run's `[s, a, r, s']` rows;
/// z = `[μ, log σ²]` of the state, the prior head's at the zero state.
#[derive(Debug, Clone)]
pub struct BeliefInference {
    encoder: BeliefEncoder,
    layout: ContextLayout,
}

impl BeliefFilter for BeliefInference {
    fn initial(&self) -> Vec<f32> {
        vec![0.0; self.encoder.gru.width()]
    }

    fn update(&self, state: &mut Vec<f32>, row: &[f32]) {
        let (o, a) = (self.layout.obs_dim, self.layout.action_dim);
        assert_eq!(row.len(), self.layout.width(), "a context row is [s, a, r, s']");
        let dev = Device::flex();
        let t = |v: &[f32]| f32_tensor(v.to_vec(), [1, v.len()], &dev);
        let x = self.encoder.inputs(t(&row[o..o + a]), t(&row[o + a + 1..]), t(&row[o + a..o + a + 1]));
        *state = host(self.encoder.gru.step(x, t(state)));
    }

    fn z(&self, state: &[f32]) -> Vec<f32> {
        let h = f32_tensor(state.to_vec(), [1, state.len()], &Device::flex());
        let (mu, logvar) = self.encoder.heads(h);
        let mut z = host(mu);
        z.extend(host(logvar));
        z
    }
}

impl TaskInference for BeliefInference {
    fn prior(&self, _rng: &mut dyn RngCore) -> Vec<f32> {
        self.z(&self.initial())
    }

    fn infer(&self, context: &[f32], _rng: &mut dyn RngCore) -> Vec<f32> {
        let mut state = self.initial();
        for row in context.chunks(self.layout.width()) {
            self.update(&mut state, row);
        }
        self.z(&state)
    }

    fn belief_filter(&self) -> Option<&dyn BeliefFilter> {
        Some(self)
    }
}

#[cfg(test)]
mod tests;
