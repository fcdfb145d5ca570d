//! CORRO (Yuan & Lu, ICML 2022) on the CSRO backbone (docs/methods.md §3.5): a transition encoder
//! over `(s, a, r, s')` with unit-length output, pre-trained by InfoNCE against negatives that
//! share the query's `(s, a)` and take `(r, s')` from a CVAE trained on the train tasks (or from
//! reward noise), then frozen for BRAC meta-training, where z is the mean of the unit
//! embeddings over the context (CSRO's aggregator). No CLUB, no DML, no Bellman gradient into φ.
//! Evaluated with the standard online (prior z = 0) protocol, like FOCAL; note that z = 0 has
//! norm 0 whereas every embedding has norm 1.
//!
//! Stages (run by [`Method::pretrain`] before the first meta-training step, reported apart from
//! it):
//! 1. `cvae` (generative negatives only): the CVAE of §3.3 on batches of train-task transitions.
//! 2. `infonce`: `encoder_steps` Adam steps of §3.2's InfoNCE, `queries` positives per step.
//!
//! With `corro.attention` z is instead CORRO's own softmax-attention pooling of the embeddings
//! ([`attention`]), whose score layer the critic loss trains. Not built: the joint
//! one-InfoNCE-step-per-BRAC-step variant (docs/corro.md).

pub mod attention;
pub mod config;
pub mod losses;

use std::path::Path;

use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use omrl_sim::seeding::StreamRng;
use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use self::attention::{AttentionEncoder, attend};
use self::losses::{cvae_loss, info_nce};
use super::csro::{MeanEncoder, task_means};
use super::{
    Encoded, EncoderLoss, Gradients, Method, MethodSpec, PretrainError, PretrainStage, Pretraining,
    Representation, StageCursor, TaskEncoder, TaskInference,
};
pub use self::config::{CorroConfig, CorroNegatives};
use crate::backbone::{
    CheckpointError, ContextLayout, MetaConfig, Protocol, SectionSpec, TaskBuffer, adam, load_module, save_module,
};
use crate::nn::{Mlp, MlpConfig, MlpInit, f32_tensor, host, l2_normalise, normal, normal_noise, ops, scalar};

/// CORRO with CVAE negatives (its default).
pub const SPEC: MethodSpec = MethodSpec {
    name: "corro",
    paper_name: "corro",
    description: "CORRO: (s,a,r,s') encoder pre-trained by InfoNCE against CVAE negatives, then frozen; online prior protocol",
    section: "docs/methods.md §3.5",
    default_protocol: Protocol::Online,
    pretrains: true,
    sections: &[SectionSpec::of::<CorroConfig>()],
    logs: &[],
    configure: |cfg| configure(cfg, CorroNegatives::Generative),
    build,
};

/// CORRO with reward-randomisation negatives (`reward_randomize`).
pub const REWARD_RANDOMIZE: MethodSpec = MethodSpec {
    name: "corro-rr",
    paper_name: "corro",
    description: "CORRO with reward-randomisation negatives r + N(0, 0.5²) instead of the CVAE; online prior protocol",
    section: "docs/methods.md §3.2, §3.5",
    default_protocol: Protocol::Online,
    pretrains: true,
    sections: &[SectionSpec::of::<CorroConfig>()],
    logs: &[],
    configure: |cfg| configure(cfg, CorroNegatives::RewardRandomize),
    build,
};

/// CORRO's switches: its negative source, no Bellman gradient, `(s, a, r, s')` contexts for
/// every family (its negatives differ in s', docs/methods.md §8).
fn configure(cfg: &mut MetaConfig, negatives: CorroNegatives) {
    cfg.edit(|c: &mut CorroConfig| c.negatives = negatives);
    // With attention pooling the Bellman gradient reaches z, hence the score layer only.
    cfg.allow_backward_z = cfg.section::<CorroConfig>().attention;
    cfg.use_next_obs_in_context = true;
}

/// Builds CORRO's networks, weights from `rng` in order: the encoder, then (generative negatives
/// only) the CVAE's encoder and decoder, then (attention pooling only) the score layer.
pub fn build(
    cfg: &MetaConfig,
    layout: &ContextLayout,
    mut rng: &mut dyn RngCore,
    device: &Device,
) -> Box<dyn Method> {
    assert!(layout.with_next_obs, "CORRO's contexts carry s'");
    let hidden = vec![cfg.encoder_size; cfg.hidden_layers];
    let encoder =
        MlpConfig::new(layout.width(), &hidden, cfg.latent_size).init(MlpInit::RLKIT, &mut rng, device);
    let o = &cfg.section::<CorroConfig>();
    let (sa, u) = (layout.obs_dim + layout.action_dim, o.cvae_latent);
    let cvae = (o.negatives == CorroNegatives::Generative).then(|| Cvae {
        encoder: MlpConfig::new(layout.width(), &[o.cvae_hidden], 2 * u).init(
            MlpInit::RLKIT,
            &mut rng,
            device,
        ),
        decoder: MlpConfig::new(sa + u, &[o.cvae_hidden], layout.obs_dim + 1).init(
            MlpInit::RLKIT,
            &mut rng,
            device,
        ),
    });
    let attention =
        o.attention.then(|| MlpConfig::new(cfg.latent_size, &[], 1).init(MlpInit::RLKIT, &mut rng, device));
    Box::new(Corro {
        encoder,
        cvae,
        attention,
        objective: o.clone(),
        layout: *layout,
        latent: cfg.latent_size,
        device: device.clone(),
    })
}

/// The negative generator (docs/methods.md §3.3): `[s, a, r, s']` → `(μ, log σ²)` of u, and `[s, a, u]` →
/// `[s', r]`, one ReLU hidden layer each.
#[derive(Module, Debug)]
pub struct Cvae {
    /// Recognition network.
    pub encoder: Mlp,
    /// Decoder.
    pub decoder: Mlp,
}

/// CORRO's encoder side on the backbone.
#[derive(Debug)]
pub struct Corro {
    encoder: Mlp,
    cvae: Option<Cvae>,
    /// The attention pooling's score layer `L → 1`, when `corro.attention` is on.
    attention: Option<Mlp>,
    objective: CorroConfig,
    layout: ContextLayout,
    latent: usize,
    device: Device,
}

const ENCODER_FILE: &str = "corro.bpk";
const CVAE_FILE: &str = "corro-cvae.bpk";
const ATTENTION_FILE: &str = "corro-attention.bpk";

/// InfoNCE and CVAE steps between saves of the pre-training (docs/robustness.md §Interruption):
/// 40 s to 2 min of the Point-Robot InfoNCE on one core (834 s for 105,000 CVAE and InfoNCE
/// steps on a Zen 5, 37 min for 100,000 InfoNCE steps on an Ice Lake beside another run).
const STEPS_BETWEEN_SAVES: usize = 5_000;

/// `count` transitions of uniformly drawn train tasks: `(task, row)` pairs.
fn draw(train: &[TaskBuffer], count: usize, rng: &mut dyn RngCore) -> Vec<(usize, usize)> {
    (0..count)
        .map(|_| {
            let t = rng.random_range(0..train.len());
            (t, rng.random_range(0..train[t].len()))
        })
        .collect()
}

impl Corro {
    /// The unit embeddings of `rows` context rows `[n, D]` (with gradient on the autodiff device).
    fn embed(&self, rows: Tensor<2>) -> Tensor<2> {
        l2_normalise(self.encoder.forward(rows))
    }

    /// Stage A: the CVAE's Adam steps; per-step losses (empty without generative negatives).
    fn train_cvae(
        &mut self,
        train: &[TaskBuffer],
        rng: &mut StreamRng,
        pretraining: &mut Pretraining<'_>,
    ) -> Result<Vec<f64>, PretrainError> {
        let Some(mut cvae) = self.cvae.take() else { return Ok(Vec::new()) };
        let o = self.objective.clone();
        let (obs, act, u) = (self.layout.obs_dim, self.layout.action_dim, o.cvae_latent);
        let device = self.device.clone();
        let mut optim = adam();
        let mut cursor = pretraining.begin::<()>("cvae", &mut optim)?;
        for step in cursor.done..o.cvae_steps {
            let picks = draw(train, o.cvae_batch, rng);
            let (mut full, mut sa, mut next, mut reward) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for &(t, i) in &picks {
                let b = &train[t];
                self.layout.push_row(&mut full, b.obs(i), b.action(i), b.reward(i), b.next_obs(i));
                sa.extend_from_slice(b.obs(i));
                sa.extend_from_slice(b.action(i));
                next.extend_from_slice(b.next_obs(i));
                reward.push(b.reward(i));
            }
            let rows = picks.len();
            let stats = cvae.encoder.forward(f32_tensor(full, [rows, self.layout.width()], &device));
            let (mean, logvar) = (stats.clone().narrow(1, 0, u), stats.narrow(1, u, u));
            let eps = normal_noise(rows, u, &mut *rng, &device);
            let latent = mean.clone().add(ops::exp(logvar.clone().mul_scalar(0.5)).mul(eps));
            let out = cvae
                .decoder
                .forward(Tensor::cat(vec![f32_tensor(sa, [rows, obs + act], &device), latent], 1));
            let predicted = (out.clone().narrow(1, 0, obs), out.narrow(1, obs, 1));
            let target = (f32_tensor(next, [rows, obs], &device), f32_tensor(reward, [rows, 1], &device));
            let loss = cvae_loss(mean, logvar, predicted, target, o.cvae_beta);
            cursor.losses.push(scalar(loss.clone().inner()));
            let grads = GradientsParams::from_grads(loss.backward(), &cvae);
            cvae = optim.step(o.lr, cvae, grads);
            cursor.done = step + 1;
            pretraining.report("cvae", cursor.done, o.cvae_steps);
            if pretraining.save_due(cursor.done, STEPS_BETWEEN_SAVES) {
                // The CVAE is out of `self` while it trains: `save` writes the rest.
                pretraining.save("cvae", &cursor, &optim, rng, &mut |dir| {
                    self.save(dir)?;
                    save_module(&cvae, &dir.join(CVAE_FILE))
                })?;
            }
        }
        self.cvae = Some(cvae);
        Ok(cursor.losses)
    }

    /// The negatives of one query `[s, a, r, s']`, appended to `out`: its `(s, a)` with `(r, s')`
    /// from `decoded` (`[s', r]` rows of the CVAE) or from reward noise.
    fn push_negatives(
        &self,
        q: (&TaskBuffer, usize),
        decoded: Option<&[f32]>,
        rng: &mut dyn RngCore,
        out: &mut Vec<f32>,
    ) {
        let (b, i) = q;
        let o = self.layout.obs_dim;
        for k in 0..self.objective.negatives_per_query {
            match decoded {
                Some(rows) => {
                    let row = &rows[k * (o + 1)..(k + 1) * (o + 1)];
                    self.layout.push_row(out, b.obs(i), b.action(i), row[o], &row[..o]);
                }
                None => {
                    let r = b.reward(i) + (self.objective.reward_std * normal(rng)) as f32;
                    self.layout.push_row(out, b.obs(i), b.action(i), r, b.next_obs(i));
                }
            }
        }
    }

    /// Stage B: InfoNCE Adam steps on the encoder; per-step losses and the [`NegativeGaps`] of
    /// the last tenth of the steps.
    fn train_encoder(
        &mut self,
        train: &[TaskBuffer],
        rng: &mut StreamRng,
        pretraining: &mut Pretraining<'_>,
    ) -> Result<StageCursor<NegativeGaps>, PretrainError> {
        let o = self.objective.clone();
        let (obs, act, width) = (self.layout.obs_dim, self.layout.action_dim, self.layout.width());
        let device = self.device.clone();
        let plain = device.clone().inner();
        let decoder = self.cvae.as_ref().map(|c| c.decoder.valid());
        let mut optim = adam();
        // The gaps are reported over the last tenth of the steps, so only those steps measure them.
        let measured_from = o.encoder_steps - o.encoder_steps.div_ceil(10);
        let mut cursor = pretraining.begin("infonce", &mut optim)?;
        let (q, k) = (o.queries, o.negatives_per_query);
        for step in cursor.done..o.encoder_steps {
            // Positives: a task, then two independent transitions of it (query and key).
            let (mut queries, mut keys, mut picks) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..q {
                let t = rng.random_range(0..train.len());
                let b = &train[t];
                let (i, j) = (rng.random_range(0..b.len()), rng.random_range(0..b.len()));
                self.layout.push_row(&mut queries, b.obs(i), b.action(i), b.reward(i), b.next_obs(i));
                self.layout.push_row(&mut keys, b.obs(j), b.action(j), b.reward(j), b.next_obs(j));
                picks.push((t, i));
            }
            // Negatives: the query's (s, a) with decoded or noisy (r, s'), without gradient.
            let decoded = decoder.as_ref().map(|dec| {
                let mut sau = Vec::with_capacity(q * k * (obs + act));
                for &(t, i) in &picks {
                    for _ in 0..k {
                        sau.extend_from_slice(train[t].obs(i));
                        sau.extend_from_slice(train[t].action(i));
                    }
                }
                let u = normal_noise(q * k, o.cvae_latent, &mut *rng, &plain);
                host(dec.forward(Tensor::cat(vec![f32_tensor(sau, [q * k, obs + act], &plain), u], 1)))
            });
            let mut negatives = Vec::with_capacity(q * k * width);
            for (n, &(t, i)) in picks.iter().enumerate() {
                let rows = decoded.as_ref().map(|d| &d[n * k * (obs + 1)..(n + 1) * k * (obs + 1)]);
                self.push_negatives((&train[t], i), rows, rng, &mut negatives);
            }
            if step >= measured_from {
                cursor.extra.push(NegativeGaps::of(&queries, &negatives, &self.layout, k));
            }
            queries.extend(keys);
            queries.extend(negatives);
            let e = self.embed(f32_tensor(queries, [2 * q + q * k, width], &device));
            let loss = info_nce(
                e.clone().narrow(0, 0, q),
                e.clone().narrow(0, q, q),
                e.narrow(0, 2 * q, q * k),
                o.temperature,
            );
            cursor.losses.push(scalar(loss.clone().inner()));
            let grads = GradientsParams::from_grads(loss.backward(), &self.encoder);
            self.encoder = optim.step(o.lr, self.encoder.clone(), grads);
            cursor.done = step + 1;
            pretraining.report("infonce", cursor.done, o.encoder_steps);
            if pretraining.save_due(cursor.done, STEPS_BETWEEN_SAVES) {
                pretraining.save("infonce", &cursor, &optim, rng, &mut |dir| self.save(dir))?;
            }
        }
        Ok(cursor)
    }

    /// The scale of the frozen representation as meta-training sees it: per train task the z
    /// of [`SCALE_CONTEXT`] random transitions (the mean of their unit embeddings), twice;
    /// returns the mean distance between different tasks' first z's and the mean distance
    /// between each task's two z's (docs/corro.md).
    fn representation_scale(&self, train: &[TaskBuffer], mut rng: &mut dyn RngCore) -> (f64, f64) {
        let encoder = self.encoder.valid();
        let plain = self.device.clone().inner();
        let mut z_of = |b: &TaskBuffer| -> Vec<f64> {
            let mut rows = Vec::with_capacity(SCALE_CONTEXT * self.layout.width());
            b.context_rows(&b.sample_indices(SCALE_CONTEXT, &mut rng), &self.layout, &mut rows);
            let e =
                l2_normalise(encoder.forward(f32_tensor(rows, [SCALE_CONTEXT, self.layout.width()], &plain)));
            host(e.mean_dim(0)).iter().map(|&v| f64::from(v)).collect()
        };
        let pairs: Vec<(Vec<f64>, Vec<f64>)> = train.iter().map(|b| (z_of(b), z_of(b))).collect();
        let dist = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
        let mut between = (0.0, 0usize);
        for (i, a) in pairs.iter().enumerate() {
            for b in &pairs[i + 1..] {
                between = (between.0 + dist(&a.0, &b.0), between.1 + 1);
            }
        }
        let within = pairs.iter().map(|(a, b)| dist(a, b)).sum::<f64>() / pairs.len() as f64;
        (between.0 / between.1.max(1) as f64, within)
    }
}

/// Context transitions per task behind each z of [`Corro::representation_scale`]: the 400
/// rows of Point-Robot's offline protocol at its last trajectory.
const SCALE_CONTEXT: usize = 400;

/// How close one InfoNCE step's negatives are to their queries (docs/corro.md): a negative
/// that repeats its query's `(r, s')` gives the loss nothing to learn from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct NegativeGaps {
    /// Mean `|r_neg − r_query|`.
    reward: f64,
    /// Mean `‖s'_neg − s'_query‖₂`.
    next_obs: f64,
    /// Mean over queries of the standard deviation of their negatives' rewards: 0 when the
    /// negative generator ignores its noise.
    reward_spread: f64,
}

impl NegativeGaps {
    /// The gaps of `negatives` (`k` rows per query, in query order) from `queries`, rows in
    /// `layout` with `s'`.
    fn of(queries: &[f32], negatives: &[f32], layout: &ContextLayout, k: usize) -> Self {
        let (w, r) = (layout.width(), layout.obs_dim + layout.action_dim);
        let (mut reward, mut next_obs, mut spread) = (0.0, 0.0, 0.0);
        let q_rows = queries.chunks_exact(w);
        let n = q_rows.len();
        for (q, negs) in q_rows.zip(negatives.chunks_exact(k * w)) {
            let rewards: Vec<f64> = negs.chunks_exact(w).map(|row| f64::from(row[r])).collect();
            let mean = rewards.iter().sum::<f64>() / k as f64;
            spread += (rewards.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / k as f64).sqrt();
            for row in negs.chunks_exact(w) {
                reward += (f64::from(row[r]) - f64::from(q[r])).abs();
                let d: f64 = row[r + 1..]
                    .iter()
                    .zip(&q[r + 1..])
                    .map(|(a, b)| f64::from(a - b) * f64::from(a - b))
                    .sum();
                next_obs += d.sqrt();
            }
        }
        let (per_query, per_negative) = (n.max(1) as f64, (n * k).max(1) as f64);
        Self {
            reward: reward / per_negative,
            next_obs: next_obs / per_negative,
            reward_spread: spread / per_query,
        }
    }
}

impl TaskEncoder for Corro {
    fn encode(&self, context: Tensor<2>, tasks: usize, _rng: &mut dyn RngCore) -> Encoded {
        // Stage C: the frozen encoder, outside the autodiff graph.
        let embeddings = Tensor::from_inner(l2_normalise(self.encoder.valid().forward(context.inner())));
        let z = match &self.attention {
            Some(score) => attend(score, embeddings.clone(), tasks),
            None => task_means(embeddings.clone(), tasks),
        };
        Encoded { z, embeddings, posterior: None }
    }

    fn encoder_loss(
        &mut self,
        _encoded: &Encoded,
        _context: &Tensor<2>,
        _task_ids: &[usize],
        _optim: &mut ModuleOptimizer,
        _want_stats: bool,
    ) -> EncoderLoss {
        EncoderLoss::default()
    }

    /// The attention's score layer steps on the critic loss's gradient; the encoder is frozen.
    fn step_encoder(&mut self, grads: &mut Gradients, optim: &mut ModuleOptimizer) {
        if let Some(score) = self.attention.take() {
            let g = GradientsParams::from_module(grads, &score);
            self.attention = Some(optim.step(self.objective.lr, score, g));
        }
    }
}

impl Method for Corro {
    fn pretrain(
        &mut self,
        train: &[TaskBuffer],
        rng: &mut StreamRng,
        pretraining: &mut Pretraining<'_>,
    ) -> Result<(), PretrainError> {
        if !pretraining.finished("cvae") {
            let cvae = self.train_cvae(train, rng, pretraining)?;
            if !cvae.is_empty() {
                pretraining.finish(PretrainStage::of("cvae", &cvae));
            }
        }
        let infonce = self.train_encoder(train, rng, pretraining)?;
        if !infonce.losses.is_empty() {
            let mut stage = PretrainStage::of("infonce", &infonce.losses);
            let gaps = &infonce.extra;
            let end = |f: fn(&NegativeGaps) -> f64| gaps.iter().map(f).sum::<f64>() / gaps.len() as f64;
            let (scale, within) = self.representation_scale(train, rng);
            for (name, value) in [
                ("negative_reward_gap", end(|g| g.reward)),
                ("negative_next_obs_gap", end(|g| g.next_obs)),
                ("negative_reward_spread", end(|g| g.reward_spread)),
                ("z_task_distance", scale),
                ("z_within_task_distance", within),
            ] {
                stage.measures.insert(name.to_owned(), value);
            }
            pretraining.finish(stage);
        }
        Ok(())
    }

    fn representation(&mut self) -> Representation<'_> {
        Representation::Task(self)
    }

    fn inference(&self) -> Box<dyn TaskInference> {
        match &self.attention {
            Some(score) => Box::new(AttentionEncoder::new(self.encoder.valid(), score.valid())),
            None => Box::new(MeanEncoder::new(self.encoder.valid(), self.latent, true)),
        }
    }

    fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        save_module(&self.encoder, &dir.join(ENCODER_FILE))?;
        if let Some(score) = &self.attention {
            save_module(score, &dir.join(ATTENTION_FILE))?;
        }
        match &self.cvae {
            Some(cvae) => save_module(cvae, &dir.join(CVAE_FILE)),
            None => Ok(()),
        }
    }

    fn load(&mut self, dir: &Path) -> Result<(), CheckpointError> {
        load_module(&mut self.encoder, &dir.join(ENCODER_FILE))?;
        if let Some(score) = &mut self.attention {
            load_module(score, &dir.join(ATTENTION_FILE))?;
        }
        match &mut self.cvae {
            Some(cvae) => load_module(cvae, &dir.join(CVAE_FILE)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests;
