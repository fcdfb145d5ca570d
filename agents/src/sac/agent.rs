//! The SAC agent: actor, twin critics with targets, learned temperature, and one update exactly
//! as pytorch_sac's `SACAgent.update` (docs/dataset.md §2.2).

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use omrl_kernels::math;
use rand::Rng;

use super::actor::actor_actions;
use super::buffer::{Batch, ReplayBuffer};
use super::config::{ADAM_EPS, SacConfig};
use crate::nn::{
    LayerWeights, Mlp, MlpConfig, MlpInit, TanhGaussian, f32_tensor, normal_noise, soft_update, target_copy,
};

/// Twin Q networks on `[s, a]` (pytorch_sac's `DoubleQCritic`, docs/dataset.md §2.2).
#[derive(Module, Debug)]
pub struct DoubleQ {
    /// First Q network.
    pub q1: Mlp,
    /// Second Q network.
    pub q2: Mlp,
}

impl DoubleQ {
    /// Both Q values `[B, 1]` of a batch of observations `[B, O]` and actions `[B, A]`.
    pub fn forward(&self, obs: Tensor<2>, action: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let x = Tensor::cat(vec![obs, action], 1);
        (self.q1.forward(x.clone()), self.q2.forward(x))
    }
}

/// Diagnostics of one [`SacAgent::update`], as pytorch_sac logs them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateStats {
    /// `MSE(Q1, y) + MSE(Q2, y)`.
    pub critic_loss: f64,
    /// `E[α·log π − min Q]`, when the actor was updated.
    pub actor_loss: Option<f64>,
    /// Temperature α after the update.
    pub alpha: f64,
    /// `−E[log π]` of the actor batch, when the actor was updated.
    pub entropy: Option<f64>,
}

/// Adam on one scalar (`log α`), with PyTorch's update rule.
#[derive(Debug, Clone)]
struct ScalarAdam {
    lr: f64,
    betas: [f64; 2],
    m: f64,
    v: f64,
    t: i32,
}

impl ScalarAdam {
    fn new(lr: f64, betas: [f64; 2]) -> Self {
        Self { lr, betas, m: 0.0, v: 0.0, t: 0 }
    }

    fn step(&mut self, x: f64, grad: f64) -> f64 {
        let [b1, b2] = self.betas;
        self.t += 1;
        self.m = b1 * self.m + (1.0 - b1) * grad;
        self.v = b2 * self.v + (1.0 - b2) * grad * grad;
        let m_hat = self.m / (1.0 - math::powi(b1, self.t));
        let v_hat = self.v / (1.0 - math::powi(b2, self.t));
        x - self.lr * m_hat / (v_hat.sqrt() + ADAM_EPS)
    }
}

/// A SAC learner on burn's flex backend (docs/dataset.md §2.2).
///
/// Networks: actor `O → H ×depth → 2A` (tanh-Gaussian head, `log σ` tanh-affine into
/// `log_std_bounds`), twin critics `O + A → H ×depth → 1` with target copies, all orthogonally
/// initialised with zero biases. Every random number comes from the RNG passed to each call.
pub struct SacAgent {
    cfg: SacConfig,
    obs_dim: usize,
    action_dim: usize,
    device: Device,
    actor: Mlp,
    critic: DoubleQ,
    critic_target: DoubleQ,
    log_alpha: f64,
    alpha_opt: ScalarAdam,
    actor_opt: ModuleOptimizer,
    critic_opt: ModuleOptimizer,
    updates: usize,
}

impl std::fmt::Debug for SacAgent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SacAgent")
            .field("cfg", &self.cfg)
            .field("obs_dim", &self.obs_dim)
            .field("action_dim", &self.action_dim)
            .field("updates", &self.updates)
            .field("alpha", &self.alpha())
            .finish_non_exhaustive()
    }
}

/// Adam as pytorch_sac configures it (`torch.optim.Adam(lr, betas)`, ε = 1e-8, no decay).
fn adam(betas: [f64; 2]) -> ModuleOptimizer {
    AdamConfig::new()
        .with_beta_1(betas[0] as f32)
        .with_beta_2(betas[1] as f32)
        .with_epsilon(ADAM_EPS as f32)
        .init()
}

impl SacAgent {
    /// A fresh agent; all weights are drawn from `rng` (actor, then Q1, then Q2).
    ///
    /// # Panics
    /// If `cfg` fails [`SacConfig::validate`].
    pub fn new(cfg: &SacConfig, obs_dim: usize, action_dim: usize, rng: &mut impl Rng) -> Self {
        if let Err(e) = cfg.validate() {
            panic!("invalid SAC config: {e}");
        }
        let device = Device::flex().autodiff();
        let hidden = vec![cfg.hidden_dim; cfg.hidden_depth];
        let actor = MlpConfig::new(obs_dim, &hidden, 2 * action_dim).init(MlpInit::Orthogonal, rng, &device);
        let q = MlpConfig::new(obs_dim + action_dim, &hidden, 1);
        let critic = DoubleQ {
            q1: q.init(MlpInit::Orthogonal, rng, &device),
            q2: q.init(MlpInit::Orthogonal, rng, &device),
        };
        Self {
            critic_target: target_copy(&critic),
            cfg: cfg.clone(),
            obs_dim,
            action_dim,
            device,
            actor,
            critic,
            log_alpha: math::ln(cfg.init_temperature),
            alpha_opt: ScalarAdam::new(cfg.alpha_lr, cfg.adam_betas),
            actor_opt: adam(cfg.adam_betas),
            critic_opt: adam(cfg.adam_betas),
            updates: 0,
        }
    }

    /// The temperature α = exp(log α).
    pub fn alpha(&self) -> f64 {
        math::exp(self.log_alpha)
    }

    /// `log α`, the parameter the temperature step updates.
    pub fn log_alpha(&self) -> f64 {
        self.log_alpha
    }

    /// Number of updates done.
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// The configuration.
    pub fn config(&self) -> &SacConfig {
        &self.cfg
    }

    /// The actor network (autodiff device).
    pub fn actor(&self) -> &Mlp {
        &self.actor
    }

    /// The critics (autodiff device).
    pub fn critic(&self) -> &DoubleQ {
        &self.critic
    }

    /// The target critics (plain device).
    pub fn critic_target(&self) -> &DoubleQ {
        &self.critic_target
    }

    /// The action for one observation: `tanh(μ)` if `deterministic`, else a sample
    /// `tanh(μ + σ·ε)` with ε from `rng`; clamped to `[−1, 1]` (pytorch_sac `act`).
    pub fn act(&self, obs: &[f64], deterministic: bool, rng: &mut impl Rng) -> Vec<f64> {
        self.act_batch(obs, deterministic, rng)
    }

    /// [`SacAgent::act`] for `n` observations at once (row-major `[n, obs_dim]`), one forward
    /// pass; ε is drawn row by row. Returns `[n, action_dim]`.
    pub fn act_batch(&self, obs: &[f64], deterministic: bool, rng: &mut impl Rng) -> Vec<f64> {
        actor_actions(&self.actor.valid(), self.cfg.log_std_bound(), self.obs_dim, obs, deterministic, rng)
    }

    /// The actor's parameters on the host, as a behaviour checkpoint stores them
    /// (docs/dataset.md §2.3 (c)); [`super::BehaviourActor`] acts from them as this agent does now.
    pub fn actor_weights(&self) -> Vec<LayerWeights> {
        self.actor.host_weights()
    }

    /// One SAC update on a minibatch of `batch_size` transitions from `buffer` (docs/dataset.md §2.2): critic
    /// step, then (every `actor_update_frequency` updates) actor and temperature steps, then
    /// (every `critic_target_update_frequency` updates, counting from the first) the soft target
    /// update. `rng` gives the minibatch indices, then the target action noise, then the actor
    /// noise.
    ///
    /// pytorch_sac keys the two frequencies on the env step; the schedule starts updating at
    /// `num_seed_steps`, which is even in every reference config, so counting updates from 0
    /// gives the same parity.
    pub fn update(&mut self, buffer: &ReplayBuffer, rng: &mut impl Rng) -> UpdateStats {
        assert_eq!((buffer.obs_dim(), buffer.action_dim()), (self.obs_dim, self.action_dim));
        let batch = buffer.sample(self.cfg.batch_size, rng);
        let critic_loss = self.update_critic(&batch, rng);
        let (mut actor_loss, mut entropy) = (None, None);
        if self.updates.is_multiple_of(self.cfg.actor_update_frequency) {
            let (loss, ent) = self.update_actor_and_alpha(&batch, rng);
            (actor_loss, entropy) = (Some(loss), Some(ent));
        }
        if self.updates.is_multiple_of(self.cfg.critic_target_update_frequency) {
            let target = self.critic_target.clone();
            self.critic_target = soft_update(target, &self.critic, self.cfg.critic_tau);
        }
        self.updates += 1;
        UpdateStats { critic_loss, actor_loss, alpha: self.alpha(), entropy }
    }

    /// Noise `[B, A]` from `rng`.
    fn noise(&self, rows: usize, rng: &mut impl Rng, device: &Device) -> Tensor<2> {
        normal_noise(rows, self.action_dim, rng, device)
    }

    /// Critic step on `y = r + not_done_no_max·γ·(min Q̄(s', a') − α·log π(a'|s'))`, `a' ~ π(s')`.
    /// The target is computed entirely off autodiff (actor snapshot, target critics).
    fn update_critic(&mut self, b: &Batch, rng: &mut impl Rng) -> f64 {
        let (bs, o, a) = (b.size, self.obs_dim, self.action_dim);
        let plain = self.device.clone().inner();
        let next_obs = f32_tensor(b.next_obs.clone(), [bs, o], &plain);
        let dist =
            TanhGaussian::from_output(self.actor.valid().forward(next_obs.clone()), self.cfg.log_std_bound());
        let next = dist.rsample(self.noise(bs, rng, &plain));
        let (tq1, tq2) = self.critic_target.forward(next_obs, next.action);
        let target_v = tq1.min_pair(tq2).sub(next.log_prob.mul_scalar(self.alpha()));
        let reward = f32_tensor(b.rewards.clone(), [bs, 1], &plain);
        let not_done = f32_tensor(b.not_done_no_max.clone(), [bs, 1], &plain);
        let y = reward.add(not_done.mul(target_v).mul_scalar(self.cfg.discount));

        let obs = f32_tensor(b.obs.clone(), [bs, o], &self.device);
        let action = f32_tensor(b.actions.clone(), [bs, a], &self.device);
        let (q1, q2) = self.critic.forward(obs, action);
        let loss = q1.sub(y.clone()).square().mean().add(q2.sub(y).square().mean());
        let value = f64::from(loss.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(loss.backward(), &self.critic);
        self.critic = self.critic_opt.step(self.cfg.critic_lr, self.critic.clone(), grads);
        value
    }

    /// Actor step on `E[α·log π(ã|s) − min Q(s, ã)]` (the critics as constants: gradients reach
    /// the actor through ã only, and none is computed for the critic weights), then the
    /// temperature step on `E[α·(−log π − H̄)]`, `H̄ = −A`. Returns (actor loss, entropy).
    fn update_actor_and_alpha(&mut self, b: &Batch, rng: &mut impl Rng) -> (f64, f64) {
        let eps = self.noise(b.size, rng, &self.device);
        let (loss, log_prob) = self.actor_loss(b, eps);
        let value = f64::from(loss.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(loss.backward(), &self.actor);
        self.actor = self.actor_opt.step(self.cfg.actor_lr, self.actor.clone(), grads);

        let entropy = -f64::from(log_prob.inner().mean().into_scalar::<f32>());
        let target_entropy = -(self.action_dim as f64);
        // d/d(log α) of mean(α·(−log π − H̄)) with α = exp(log α).
        let grad = self.alpha() * (entropy - target_entropy);
        self.log_alpha = self.alpha_opt.step(self.log_alpha, grad);
        (value, entropy)
    }

    /// The actor loss `E[α·log π(ã|s) − min Q(s, ã)]` with `ã` from noise `eps`, through a copy
    /// of the critics whose parameters do not require gradients, and `log π(ã|s)` `[B, 1]`.
    fn actor_loss(&self, b: &Batch, eps: Tensor<2>) -> (Tensor<1>, Tensor<2>) {
        let obs = f32_tensor(b.obs.clone(), [b.size, self.obs_dim], &self.device);
        let dist = TanhGaussian::from_output(self.actor.forward(obs.clone()), self.cfg.log_std_bound());
        let s = dist.rsample(eps);
        let (q1, q2) = self.critic.clone().no_grad().forward(obs, s.action);
        let loss = s.log_prob.clone().mul_scalar(self.alpha()).sub(q1.min_pair(q2)).mean();
        (loss, s.log_prob)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use omrl_sim::seeding::stream;

    #[test]
    fn the_actor_loss_gives_no_gradient_to_the_critics() {
        let cfg = SacConfig::ci();
        let mut rng = stream(0, &["test", "actor-grads"]);
        let agent = SacAgent::new(&cfg, 2, 2, &mut rng);
        let mut buffer = ReplayBuffer::new(2, 2, 64);
        for k in 0..64 {
            let x = f64::from(k) / 64.0;
            buffer.push(&[x, -x], &[0.5, -0.5], -x, &[x, x], false, false);
        }
        let batch = buffer.sample(cfg.batch_size, &mut rng);
        let (loss, _) = agent.actor_loss(&batch, agent.noise(batch.size, &mut rng, &agent.device));
        let mut grads = loss.backward();
        assert!(GradientsParams::from_module(&mut grads, &agent.critic).is_empty());
        assert_eq!(GradientsParams::from_module(&mut grads, &agent.actor).len(), 6);
    }

    #[test]
    fn scalar_adam_matches_the_pytorch_rule() {
        // The first step moves by lr·sign(g) (bias-corrected m/√v = g/|g|), up to ε; the second
        // value is torch.optim.Adam's, worked by hand.
        let mut adam = ScalarAdam::new(0.1, [0.9, 0.999]);
        assert!((adam.step(1.0, 3.0) - 0.9).abs() < 1e-9);
        assert!((adam.step(0.9, -2.0) - 0.885_547_947).abs() < 1e-9);
    }
}
