//! BOReL's belief VAE (docs/methods.md §4.1–§4.2, VariBAD's `RNNEncoder` and decoders): per-part
//! ReLU embeddings of `(a, s', r)`, a one-layer GRU, linear `μ` / `log σ²` heads, and
//! deterministic decoders that reconstruct every transition of a sequence from the belief at
//! every time step, trained by the ELBO with a KL between consecutive beliefs.

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::Rng;

use super::config::BorelConfig;
use crate::nn::{Activation, Mlp, MlpConfig, MlpInit, f32_tensor, init, normal_noise, ops};

/// A linear layer `inp → out` with PyTorch's default init (`U(±1/√fan_in)`, where `fan_in` may
/// be wider than `inp` for one block of a layer split over its input), or orthogonal weights and
/// zero biases (BOReL's GRU).
fn linear(
    inp: usize,
    out: usize,
    fan_in: usize,
    bias: bool,
    orthogonal: bool,
    rng: &mut impl Rng,
    device: &Device,
) -> Linear {
    let bound = 1.0 / (fan_in as f64).sqrt();
    let weight = if orthogonal {
        init::orthogonal_weight(inp, out, rng)
    } else {
        init::uniform(inp * out, bound, rng)
    };
    let bias = bias.then(|| if orthogonal { vec![0.0; out] } else { init::uniform(out, bound, rng) });
    let weight = init::param(weight, [inp, out], rng, device);
    Linear { weight, bias: bias.map(|b| init::param(b, [out], rng, device)) }
}

/// A one-layer ReLU embedding (`utl.FeatureExtractor`).
fn embedding(inp: usize, out: usize, rng: &mut impl Rng, device: &Device) -> Mlp {
    MlpConfig::new(inp, &[], out).with_output_activation(Activation::Relu).init(MlpInit::Torch, rng, device)
}

/// A GRU cell with PyTorch's gate equations (`r`, `z`, `n` blocks of the `3H`-wide layers):
/// `h' = (1 − z) ⊙ n + z ⊙ h`, `n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))`.
#[derive(Module, Debug)]
pub struct GruCell {
    /// `x → [r | z | n]`.
    pub input: Linear,
    /// `h → [r | z | n]`.
    pub hidden: Linear,
}

impl GruCell {
    /// Orthogonal weights and zero biases (BOReL's `RNNEncoder` init).
    pub fn new(inp: usize, width: usize, rng: &mut impl Rng, device: &Device) -> Self {
        Self {
            input: linear(inp, 3 * width, inp, true, true, rng, device),
            hidden: linear(width, 3 * width, width, true, true, rng, device),
        }
    }

    /// Hidden width H.
    pub fn width(&self) -> usize {
        self.hidden.weight.dims()[0]
    }

    /// One step on rows `x` `[n, in]` from hidden `h` `[n, H]`.
    pub fn step(&self, x: Tensor<2>, h: Tensor<2>) -> Tensor<2> {
        let w = self.width();
        let (gi, gh) = (ops::linear(x, &self.input), ops::linear(h.clone(), &self.hidden));
        let r = ops::sigmoid(gi.clone().narrow(1, 0, w).add(gh.clone().narrow(1, 0, w)));
        let z = ops::sigmoid(gi.clone().narrow(1, w, w).add(gh.clone().narrow(1, w, w)));
        let n = ops::tanh(gi.narrow(1, 2 * w, w).add(r.mul(gh.narrow(1, 2 * w, w))));
        n.clone().add(z.mul(h.sub(n)))
    }
}

/// The recurrent belief encoder q(z | a_{≤t}, s'_{≤t}, r_{≤t}) (docs/methods.md §4.1).
#[derive(Module, Debug)]
pub struct BeliefEncoder {
    /// a → 16.
    pub action: Mlp,
    /// s' → 32.
    pub state: Mlp,
    /// r → 16.
    pub reward: Mlp,
    /// GRU over the 64-wide concatenation.
    pub gru: GruCell,
    /// `fc_mu`.
    pub mu: Mlp,
    /// `fc_logvar`.
    pub logvar: Mlp,
}

impl BeliefEncoder {
    /// Fresh weights from `rng` in field order.
    pub fn new(obs: usize, act: usize, o: &BorelConfig, rng: &mut impl Rng, device: &Device) -> Self {
        let action = embedding(act, o.action_embed, rng, device);
        let state = embedding(obs, o.state_embed, rng, device);
        let reward = embedding(1, o.reward_embed, rng, device);
        let gru = GruCell::new(o.action_embed + o.state_embed + o.reward_embed, o.gru_hidden, rng, device);
        let head =
            |rng: &mut _| MlpConfig::new(o.gru_hidden, &[], o.latent).init(MlpInit::Torch, rng, device);
        Self { action, state, reward, gru, mu: head(rng), logvar: head(rng) }
    }

    /// The GRU inputs of transitions: `[emb(a), emb(s'), emb(r)]` of rows `[n, ·]`.
    pub fn inputs(&self, actions: Tensor<2>, next_obs: Tensor<2>, rewards: Tensor<2>) -> Tensor<2> {
        Tensor::cat(
            vec![self.action.forward(actions), self.state.forward(next_obs), self.reward.forward(rewards)],
            1,
        )
    }

    /// `(μ, log σ²)` of hidden states `[n, H]`.
    pub fn heads(&self, h: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        (self.mu.forward(h.clone()), self.logvar.forward(h))
    }

    /// `(μ, log σ²)` `[e, T + 1, L]` of every step `0…T` of `batch`'s sequences, from its
    /// `[actions, next_obs, rewards]` tensors ([`SequenceBatch::tensors`]).
    pub fn latents(&self, batch: &SequenceBatch, parts: [&Tensor<2>; 3]) -> (Tensor<3>, Tensor<3>) {
        let (e, t) = (batch.e, batch.t);
        let [actions, next_obs, rewards] = parts;
        let inputs = self.inputs(actions.clone(), next_obs.clone(), rewards.clone());
        let hs = self.hidden_states(inputs, e, t);
        let width = hs.dims()[2];
        let (mu, logvar) = self.heads(hs.reshape([e * (t + 1), width]));
        let l = mu.dims()[1];
        (mu.reshape([e, t + 1, l]), logvar.reshape([e, t + 1, l]))
    }

    /// Hidden states `h_0 = 0, h_1, …, h_T` of `e` sequences of `t` steps, from GRU inputs
    /// `[e·t, in]` (sequence-major): `[e, t + 1, H]`.
    pub fn hidden_states(&self, inputs: Tensor<2>, e: usize, t: usize) -> Tensor<3> {
        let width = self.gru.width();
        let inputs = inputs.reshape([e, t, self.gru.input.weight.dims()[0]]);
        let mut h = Tensor::zeros([e, width], &inputs.device());
        let mut states = vec![h.clone()];
        for k in 0..t {
            let x = inputs.clone().narrow(1, k, 1).reshape([e, inputs.dims()[2]]);
            h = self.gru.step(x, h);
            states.push(h.clone());
        }
        Tensor::stack(states, 1)
    }
}

/// Which transition parts a decoder reads next to z (docs/methods.md §4.2, §4.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecoderTarget {
    /// r from `[z, emb(s'), emb(a), emb(s)]` (`input_action = input_prev_state = True`).
    Reward,
    /// s' from `[z, emb(s), emb(a)]` (`StateTransitionDecoder`).
    State,
}

/// A deterministic decoder with its own embeddings. Its first layer over `[z, features]` is held
/// as two blocks (`z` without bias, features with it) so each latent and each transition are
/// multiplied once and every (latent, transition) pair costs an addition (same function and
/// init as one layer over the concatenation).
#[derive(Module, Debug)]
pub struct Decoder {
    /// s' → 32 (reward decoder only).
    pub next_state: Option<Mlp>,
    /// a → 16.
    pub action: Mlp,
    /// s → 32.
    pub state: Mlp,
    /// The first layer's z block.
    pub first_z: Linear,
    /// The first layer's feature block (with the layer's bias).
    pub first_features: Linear,
    /// The remaining layers (ReLU between, linear output).
    pub head: Mlp,
}

impl Decoder {
    /// Fresh weights from `rng` in field order.
    pub fn new(
        target: DecoderTarget,
        obs: usize,
        act: usize,
        o: &BorelConfig,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Self {
        let next_state =
            (target == DecoderTarget::Reward).then(|| embedding(obs, o.state_embed, rng, device));
        let action = embedding(act, o.action_embed, rng, device);
        let state = embedding(obs, o.state_embed, rng, device);
        let features = o.action_embed + o.state_embed + next_state.as_ref().map_or(0, |_| o.state_embed);
        let first = o.decoder_hidden[0];
        let fan_in = o.latent + features;
        let first_z = linear(o.latent, first, fan_in, false, false, rng, device);
        let first_features = linear(features, first, fan_in, true, false, rng, device);
        let out = match target {
            DecoderTarget::Reward => 1,
            DecoderTarget::State => obs,
        };
        let head = MlpConfig::new(first, &o.decoder_hidden[1..], out).init(MlpInit::Torch, rng, device);
        Self { next_state, action, state, first_z, first_features, head }
    }

    /// The first layer's feature block of transitions `[n, ·]`: `[n, first hidden]`.
    pub fn features(&self, obs: Tensor<2>, actions: Tensor<2>, next_obs: Tensor<2>) -> Tensor<2> {
        let mut parts = Vec::with_capacity(3);
        if let Some(next) = &self.next_state {
            parts.push(next.forward(next_obs));
        }
        parts.push(self.action.forward(actions));
        parts.push(self.state.forward(obs));
        ops::linear(Tensor::cat(parts, 1), &self.first_features)
    }

    /// Predictions for every (latent, transition) pair: latents `[e, k, L]`, feature blocks
    /// `[e, t, F]` → `[e, k, t, out]`.
    pub fn decode(&self, z: Tensor<3>, features: Tensor<3>) -> Tensor<4> {
        let ([e, k, l], [_, t, f]) = (z.dims(), features.dims());
        let zb = ops::linear(z.reshape([e * k, l]), &self.first_z).reshape([e, k, 1, f]).expand([e, k, t, f]);
        let fb = features.reshape([e, 1, t, f]).expand([e, k, t, f]);
        let h = relu(zb.add(fb)).reshape([e * k * t, f]);
        let out = self.head.forward(h);
        let w = out.dims()[1];
        out.reshape([e, k, t, w])
    }
}

/// The whole VAE, one optimiser state per parameter.
#[derive(Module, Debug)]
pub struct BeliefVae {
    /// The recurrent encoder.
    pub encoder: BeliefEncoder,
    /// The reward decoder.
    pub reward: Decoder,
    /// The state decoder (`decode_state`).
    pub state: Option<Decoder>,
}

impl BeliefVae {
    /// Fresh weights from `rng`: encoder, reward decoder, state decoder.
    pub fn new(obs: usize, act: usize, o: &BorelConfig, rng: &mut impl Rng, device: &Device) -> Self {
        let encoder = BeliefEncoder::new(obs, act, o, rng, device);
        let reward = Decoder::new(DecoderTarget::Reward, obs, act, o, rng, device);
        let state = o.decode_state.then(|| Decoder::new(DecoderTarget::State, obs, act, o, rng, device));
        Self { encoder, reward, state }
    }
}

/// `e` padded sequences of `t` steps, sequence-major rows, with the true length of each.
#[derive(Debug, Clone)]
pub struct SequenceBatch {
    /// Sequences.
    pub e: usize,
    /// Steps per (padded) sequence.
    pub t: usize,
    /// True length of each sequence (≥ 1).
    pub lens: Vec<usize>,
    /// `[e·t, O]`.
    pub obs: Vec<f32>,
    /// `[e·t, A]`.
    pub actions: Vec<f32>,
    /// `[e·t]`.
    pub rewards: Vec<f32>,
    /// `[e·t, O]`.
    pub next_obs: Vec<f32>,
}

impl SequenceBatch {
    /// `[obs, actions, rewards, next_obs]` as `[e·t, ·]` tensors on `device`.
    pub fn tensors(&self, device: &Device) -> [Tensor<2>; 4] {
        let rows = self.e * self.t;
        let (o, a) = (self.obs.len() / rows, self.actions.len() / rows);
        [(&self.obs, o), (&self.actions, a), (&self.rewards, 1), (&self.next_obs, o)]
            .map(|(v, w)| f32_tensor(v.clone(), [rows, w], device))
    }
}

/// The ELBO terms of one batch, each a mean over sequences.
#[derive(Debug)]
pub struct Elbo {
    /// `rew_loss_coeff·Σ_t rew_loss_t + state_loss_coeff·Σ_t state_loss_t + kl_weight·Σ_t KL_t`.
    pub loss: Tensor<1>,
    /// `Σ_t rew_loss_t`.
    pub reward: Tensor<1>,
    /// `Σ_t KL_t`.
    pub kl: Tensor<1>,
}

/// KL(N(μ, σ²) ‖ N(μ_p, σ_p²)) summed over the last dimension (closed form, `compute_kl_loss`).
pub fn gaussian_kl(
    mu: Tensor<3>,
    logvar: Tensor<3>,
    prior_mu: Tensor<3>,
    prior_logvar: Tensor<3>,
) -> Tensor<2> {
    let ratio = ops::exp(logvar.clone()).add(mu.sub(prior_mu).square()).div(ops::exp(prior_logvar.clone()));
    let terms = prior_logvar.sub(logvar).add(ratio).sub_scalar(1.0).mul_scalar(0.5);
    let [e, t, _] = terms.dims();
    terms.sum_dim(2).reshape([e, t])
}

/// Per-sequence Σ over the chosen latents of the mean over the sequence's transitions of the
/// squared error averaged over output dims: predictions `[e, k, t, w]`, targets `[e, t, w]`,
/// transition mask `[e, t]` (1 on real rows), latent mask `[e, k]`: `[e]`.
fn reconstruction(
    pred: Tensor<4>,
    target: Tensor<3>,
    step_mask: Tensor<2>,
    latent_mask: Tensor<2>,
) -> Tensor<1> {
    let [e, k, t, w] = pred.dims();
    let err =
        pred.sub(target.reshape([e, 1, t, w]).expand([e, k, t, w])).square().mean_dim(3).reshape([e, k, t]);
    let lens = step_mask.clone().sum_dim(1);
    let per_latent = err
        .mul(step_mask.reshape([e, 1, t]).expand([e, k, t]))
        .sum_dim(2)
        .reshape([e, k])
        .div(lens.expand([e, k]));
    per_latent.mul(latent_mask).sum_dim(1).reshape([e])
}

impl BeliefVae {
    /// The ELBO of `batch` (docs/methods.md §4.2): latents for t = 0…T (prior included), each decoding all the
    /// sequence's transitions, KL(q_t ‖ q_{t−1}) with q_{−1} = N(0, I); latents beyond a
    /// sequence's length and padded transitions are masked. With `subsample_elbos = Some(k)`, k
    /// latent indices drawn with replacement from `rng` (shared by the batch) decode instead of
    /// all; reparameterisation noise is drawn from `rng` after them.
    pub fn elbo(
        &self,
        batch: &SequenceBatch,
        o: &BorelConfig,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Elbo {
        let (e, t) = (batch.e, batch.t);
        let obs_dim = batch.obs.len() / (e * t);
        let [obs, actions, rewards, next_obs] = batch.tensors(device);
        let (mu, logvar) = self.encoder.latents(batch, [&actions, &next_obs, &rewards]);
        let l = o.latent;

        let mask = |rows: usize, keep: &dyn Fn(usize, usize) -> bool| {
            let v: Vec<f32> =
                (0..e * rows).map(|i| if keep(i / rows, i % rows) { 1.0 } else { 0.0 }).collect();
            Tensor::<2>::from_data(TensorData::new(v, [e, rows]), device)
        };
        let step_mask = mask(t, &|s, k| k < batch.lens[s]);
        let latent_mask = mask(t + 1, &|s, k| k <= batch.lens[s]);

        // KL(q_t ‖ q_{t−1}) for t = 0…T, q_{−1} = N(0, I).
        let zeros = Tensor::<3>::zeros([e, 1, l], device);
        let prior_mu = Tensor::cat(vec![zeros.clone(), mu.clone().narrow(1, 0, t)], 1);
        let prior_logvar = Tensor::cat(vec![zeros, logvar.clone().narrow(1, 0, t)], 1);
        let kl = gaussian_kl(mu.clone(), logvar.clone(), prior_mu, prior_logvar)
            .mul(latent_mask.clone())
            .sum_dim(1)
            .mean();

        // The decoding latents: all, or a shared subsample.
        let (mu_d, logvar_d, latent_mask_d) = match o.subsample_elbos {
            None => (mu, logvar, latent_mask),
            Some(k) => {
                let idx: Vec<i64> = (0..k).map(|_| rng.random_range(0..=t) as i64).collect();
                let idx = Tensor::<1, Int>::from_data(TensorData::new(idx, [k]), device);
                (mu.select(1, idx.clone()), logvar.select(1, idx.clone()), latent_mask.select(1, idx))
            }
        };
        let k = mu_d.dims()[1];
        let eps = normal_noise(e * k, l, rng, device).reshape([e, k, l]);
        let z = mu_d.add(ops::exp(logvar_d.mul_scalar(0.5)).mul(eps));

        let features = self.reward.features(obs.clone(), actions.clone(), next_obs.clone());
        let f = features.dims()[1];
        let pred = self.reward.decode(z.clone(), features.reshape([e, t, f]));
        let reward =
            reconstruction(pred, rewards.reshape([e, t, 1]), step_mask.clone(), latent_mask_d.clone()).mean();
        let mut loss =
            reward.clone().mul_scalar(o.reward_loss_weight).add(kl.clone().mul_scalar(o.kl_weight));
        if let Some(dec) = &self.state {
            let features = dec.features(obs, actions, next_obs.clone());
            let f = features.dims()[1];
            let pred = dec.decode(z, features.reshape([e, t, f]));
            let state =
                reconstruction(pred, next_obs.reshape([e, t, obs_dim]), step_mask, latent_mask_d).mean();
            loss = loss.add(state.mul_scalar(o.state_loss_weight));
        }
        Elbo { loss, reward, kl }
    }
}
