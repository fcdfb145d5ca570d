//! The offline meta-RL learner on the common backbone: its networks and one training step,
//! exactly in the order of docs/backbone.md §3.3 (`CSROSoftActorCritic._take_step`), with the
//! method's encoder and encoder losses plugged in through [`Method`] (docs/methods.md §0). Read
//! [`MetaLearner::train_step`] top to bottom next to the spec; each block is labelled with its
//! step number.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use omrl_sim::seeding::StreamRng;
use rand::Rng;
use rand::RngCore;
use rand::seq::index;

use super::brac::{kl_dual_estimate, output_penalty, read_alpha};
use super::losses::{policy_loss, q_target, twin_q_loss, v_loss};
use super::method::{Encoded, EncoderLoss, Method, MethodSpec, Representation, TaskInference};
use super::policy::{BeliefFilter, MetaPolicy};
use super::pretrain::{PretrainError, Pretraining};
use super::{ContextLayout, Logged, MetaConfig, StepStats, Summary, TaskBuffer, sample_context, sample_sac};
use crate::nn::{
    LogStdBound, Mlp, MlpConfig, MlpInit, TanhCorrection, TanhGaussian, f32_tensor, host, normal_noise,
    scalar, soft_update, target_copy, uniform_noise,
};

/// Adam's ε: PyTorch's default (burn's is 1e-5); betas are PyTorch's defaults (docs/backbone.md §3.4).
const ADAM_EPS: f32 = 1e-8;

/// rlkit's policy-head init bound (`TanhGaussianPolicy`, `init_w = 1e-3`, docs/backbone.md §3.2).
const POLICY_INIT: MlpInit = MlpInit::FanIn { last_layer_bound: 1e-3 };

/// Twin Q networks on `[s, a, z]` (docs/backbone.md §3.2), one optimiser state per parameter.
#[derive(Module, Debug)]
pub struct Critics {
    /// Q1.
    pub q1: Mlp,
    /// Q2.
    pub q2: Mlp,
}

impl Critics {
    /// `(Q1, Q2)` of the rows `[s, a, z]`.
    pub fn forward(&self, x: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        (self.q1.forward(x.clone()), self.q2.forward(x))
    }
}

/// The backbone's trained networks (docs/backbone.md §3.2): twin Q, V, the policy and the BRAC dual critic. The
/// target V lives beside it in [`MetaLearner`]; the encoder belongs to the [`Method`].
#[derive(Module, Debug)]
pub struct BackboneModel {
    /// Q1 and Q2 on `[s, a, z]`.
    pub critics: Critics,
    /// V on `[s, z]`.
    pub v: Mlp,
    /// Tanh-Gaussian policy on `[s, z]` → `[μ | log σ]`.
    pub policy: Mlp,
    /// BRAC dual critic c on `[s, a, z]` (logit).
    pub dual: Mlp,
}

impl BackboneModel {
    /// Fresh networks with rlkit's init (docs/backbone.md §3.2), drawn from `rng` in field order.
    /// `z_width` is the width of the method's z ([`Method::z_width`]).
    pub fn new(
        cfg: &MetaConfig,
        layout: &ContextLayout,
        z_width: usize,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Self {
        let (o, a, l) = (layout.obs_dim, layout.action_dim, z_width);
        let net = vec![cfg.net_size; cfg.hidden_layers];
        Self {
            critics: Critics {
                q1: MlpConfig::new(o + a + l, &net, 1).init(MlpInit::RLKIT, rng, device),
                q2: MlpConfig::new(o + a + l, &net, 1).init(MlpInit::RLKIT, rng, device),
            },
            v: MlpConfig::new(o + l, &net, 1).init(MlpInit::RLKIT, rng, device),
            policy: MlpConfig::new(o + l, &net, 2 * a).init(POLICY_INIT, rng, device),
            dual: MlpConfig::new(o + a + l, &net, 1).init(MlpInit::RLKIT, rng, device),
        }
    }
}

/// A method on the backbone: networks, optimiser state, BRAC α and step counter (docs/backbone.md §3.2–§3.4).
///
/// One Adam state per parameter serves every network; each network steps with its own learning
/// rate, which is what the reference's separate `torch.optim.Adam` objects do.
pub struct MetaLearner {
    spec: &'static MethodSpec,
    /// Shared, so a training step holds it without copying the method sections' tables.
    cfg: std::sync::Arc<MetaConfig>,
    layout: ContextLayout,
    device: Device,
    method: Box<dyn Method>,
    model: BackboneModel,
    v_target: Mlp,
    optim: ModuleOptimizer,
    alpha_raw: f64,
    steps: u64,
}

impl std::fmt::Debug for MetaLearner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MetaLearner")
            .field("method", &self.spec.name)
            .field("layout", &self.layout)
            .field("steps", &self.steps)
            .field("alpha_raw", &self.alpha_raw)
            .finish_non_exhaustive()
    }
}

/// Adam as the reference configures it (docs/backbone.md §3.4).
pub(crate) fn adam() -> ModuleOptimizer {
    AdamConfig::new().with_epsilon(ADAM_EPS).init()
}

/// Concatenates row blocks column-wise.
fn cat(parts: Vec<Tensor<2>>) -> Tensor<2> {
    Tensor::cat(parts, 1)
}

/// `z` `[T, L]` repeated for each of the `b` rows of its task: `[T·B, L]`, task-major (docs/backbone.md §3.2).
fn broadcast_z(z: Tensor<2>, b: usize) -> Tensor<2> {
    let [t, l] = z.dims();
    z.unsqueeze_dim::<3>(1).repeat_dim(1, b).reshape([t * b, l])
}

/// The z of one training step's SAC rows (docs/backbone.md §3.3 step 2).
struct StepZ {
    /// `[T·B, W]`, with gradient into a task-level encoder.
    z_b: Tensor<2>,
    /// The same, detached.
    z_sg: Tensor<2>,
    /// What V̄ sees with s' (plain device): sg(z) for task-level z, z_{t+1} for beliefs.
    z_next: Tensor<2>,
    /// A task-level encoder's output and the context it encoded.
    task: Option<(Encoded, Tensor<2>)>,
}

impl MetaLearner {
    /// A fresh learner of `spec`'s method for data in `layout`; weights from `rng` (docs/backbone.md §3.2: the
    /// method's encoder side first, then Q1, Q2, V, the policy and c), target V a copy of V.
    /// `cfg` is used as given (apply `spec.configure` first to get the method's reference config).
    ///
    /// # Panics
    /// If `cfg` fails [`MetaConfig::validate`] or disagrees with `layout` about s' in contexts.
    pub fn new(
        spec: &'static MethodSpec,
        cfg: &MetaConfig,
        layout: ContextLayout,
        rng: &mut impl Rng,
    ) -> Self {
        if let Err(e) = cfg.validate() {
            panic!("invalid meta-training config: {e}");
        }
        assert_eq!(layout.with_next_obs, cfg.use_next_obs_in_context, "context layout and config disagree");
        let device = Device::flex().autodiff();
        let method = (spec.build)(cfg, &layout, rng, &device);
        let model = BackboneModel::new(cfg, &layout, method.z_width(cfg), rng, &device);
        Self {
            spec,
            method,
            v_target: target_copy(&model.v),
            cfg: std::sync::Arc::new(cfg.clone()),
            layout,
            device,
            model,
            optim: adam(),
            alpha_raw: cfg.brac.alpha_init,
            steps: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &MetaConfig {
        &self.cfg
    }

    /// The context layout.
    pub fn layout(&self) -> ContextLayout {
        self.layout
    }

    /// Training steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The raw (unclipped) BRAC α variable.
    pub fn alpha_raw(&self) -> f64 {
        self.alpha_raw
    }

    /// The method.
    pub fn spec(&self) -> &'static MethodSpec {
        self.spec
    }

    /// The backbone networks.
    pub fn model(&self) -> &BackboneModel {
        &self.model
    }

    /// The method's encoder side.
    pub fn method(&self) -> &dyn Method {
        self.method.as_ref()
    }

    /// The target V.
    pub fn v_target(&self) -> &Mlp {
        &self.v_target
    }

    /// Replaces the trained state by saved parts (see `backbone::checkpoint`).
    pub(crate) fn restore(
        &mut self,
        model: BackboneModel,
        v_target: Mlp,
        optim: ModuleOptimizer,
        alpha_raw: f64,
        steps: u64,
    ) {
        (self.model, self.v_target, self.optim, self.alpha_raw, self.steps) =
            (model, v_target, optim, alpha_raw, steps);
    }

    /// The method's encoder side, mutably (for checkpoint loading).
    pub(crate) fn method_mut(&mut self) -> &mut dyn Method {
        self.method.as_mut()
    }

    /// The optimiser state (for checkpoints).
    pub(crate) fn optimizer(&self) -> &ModuleOptimizer {
        &self.optim
    }

    /// A policy on the plain device for the test protocols (docs/protocols.md §4).
    pub fn eval_policy(&self) -> EvalPolicy {
        EvalPolicy {
            inference: self.method.inference(),
            policy: self.model.policy.valid(),
            layout: self.layout,
            latent: self.method.z_width(&self.cfg),
        }
    }

    /// Runs the method's pre-training (CORRO's CVAE and InfoNCE stages, BOReL's VAE; nothing for
    /// the others) on the train tasks' buffers before the first training step, every draw from
    /// `rng` (docs/methods.md §0, §8). When `pretraining` resumes a save, the method's networks
    /// and `rng`'s position are restored from it first, so the result is that of a pre-training
    /// that never stopped (docs/robustness.md §Interruption). Call it once on a fresh learner;
    /// its effect is part of the method's saved networks, so a restored learner does not repeat
    /// it.
    pub fn pretrain(
        &mut self,
        train: &[TaskBuffer],
        rng: &mut StreamRng,
        pretraining: &mut Pretraining<'_>,
    ) -> Result<(), PretrainError> {
        assert_eq!(self.steps, 0, "pre-training comes before the first training step");
        assert!(
            !train.is_empty() && train.iter().all(|b| !b.is_empty()),
            "pre-training reads non-empty train buffers"
        );
        if let Some((state, dir)) = pretraining.resumed() {
            rng.set_word_pos(state.word_pos(dir)?);
            self.method.load(dir)?;
        }
        self.method.pretrain(train, rng, pretraining)
    }

    /// The policy's tanh-Gaussian on rows `[s, z]`.
    fn policy_dist(&self, policy: &Mlp, obs: Tensor<2>, z: Tensor<2>) -> TanhGaussian {
        TanhGaussian::from_output(policy.forward(cat(vec![obs, z])), LogStdBound::CSRO)
    }

    /// One training step on a meta-batch of `meta_batch` distinct tasks drawn from `train`
    /// (the train tasks' buffers, indexed 0..), every random number from `rng` in this order:
    /// task indices, SAC batch, context and the method's encoder noise (task-level encoders only;
    /// per-transition beliefs draw nothing), policy noise, then per dual-critic step (a fresh SAC
    /// batch and policy noise from the second on) the interpolation weights.
    /// Returns the step's diagnostics when `want_stats` (they cost host reads).
    ///
    /// # Panics
    /// If `train` has fewer tasks than `meta_batch` or a buffer is empty.
    pub fn train_step(
        &mut self,
        train: &[TaskBuffer],
        rng: &mut impl Rng,
        want_stats: bool,
    ) -> Option<StepStats> {
        let cfg = std::sync::Arc::clone(&self.cfg);
        let (t, b, n) = (cfg.meta_batch, cfg.batch_size, cfg.embedding_batch_size);
        let (o, a) = (self.layout.obs_dim, self.layout.action_dim);
        let dev = self.device.clone();
        let plain = dev.clone().inner();
        assert!(train.len() >= t, "{} train tasks cannot fill a meta-batch of {t}", train.len());

        // 1. Meta-batch of T distinct tasks (`mb_replace = False`) and SAC batch.
        let task_ids = index::sample(rng, train.len(), t).into_vec();
        let buffers: Vec<&TaskBuffer> = task_ids.iter().map(|&i| &train[i]).collect();
        let batch = sample_sac(&buffers, b, rng);
        let rows = t * b;
        let obs = f32_tensor(batch.obs.clone(), [rows, o], &dev);
        let actions = f32_tensor(batch.actions.clone(), [rows, a], &dev);
        let next_obs = f32_tensor(batch.next_obs.clone(), [rows, o], &plain);

        // 2. z per SAC row: the method's task-level z of a context (CSRO: mean_n φ(C)) broadcast to
        //    the task's rows, or the method's belief per transition (BOReL, whose V̄ sees z_{t+1}).
        //    The policy, V and c see sg(z).
        let zw = self.method.z_width(&cfg);
        let step_z = match self.method.representation() {
            Representation::Task(encoder) => {
                let context = sample_context(&buffers, n, &self.layout, rng);
                let ctx = f32_tensor(context, [t * n, self.layout.width()], &dev);
                let encoded = encoder.encode(ctx.clone(), t, rng);
                let z_b = broadcast_z(encoded.z.clone(), b);
                StepZ {
                    z_sg: z_b.clone().detach(),
                    z_next: z_b.clone().detach().inner(),
                    z_b,
                    task: Some((encoded, ctx)),
                }
            }
            Representation::Transition(beliefs) => {
                let (z, z_next) = beliefs.beliefs(train, &task_ids, &batch.rows);
                let z = f32_tensor(z, [rows, zw], &dev);
                StepZ { z_b: z.clone(), z_sg: z, z_next: f32_tensor(z_next, [rows, zw], &plain), task: None }
            }
        };
        let z_sg = step_z.z_sg.clone();
        let eps = normal_noise(rows, a, rng, &dev);
        let dist = self.policy_dist(&self.model.policy, obs.clone(), z_sg.clone());
        let sample = dist.rsample_with(eps, TanhCorrection::RLKIT);

        // 4. Dual critic: c_iter Adam steps on −mean D̂(s, sg ã, a, sg z) + penalty, the 2nd and
        //    later on fresh SAC batches with fresh policy samples (same context and task z; a
        //    per-transition z is looked up for the fresh rows).
        let mut dual_loss_value = None;
        if cfg.brac.use_brac {
            for k in 0..cfg.brac.c_iter {
                let (s_k, a_k, ap_k, z_k) = if k == 0 {
                    (obs.clone(), actions.clone(), sample.action.clone().detach(), z_sg.clone())
                } else {
                    let fresh = sample_sac(&buffers, b, rng);
                    let z_k = match self.method.representation() {
                        Representation::Task(_) => z_sg.clone(),
                        Representation::Transition(beliefs) => {
                            f32_tensor(beliefs.beliefs(train, &task_ids, &fresh.rows).0, [rows, zw], &dev)
                        }
                    };
                    let s_k = f32_tensor(fresh.obs, [rows, o], &dev);
                    let a_k = f32_tensor(fresh.actions, [rows, a], &dev);
                    let eps = normal_noise(rows, a, rng, &plain);
                    let policy = self.model.policy.valid();
                    let d = self.policy_dist(&policy, s_k.clone().inner(), z_k.clone().inner());
                    let ap = Tensor::from_inner(d.rsample_with(eps, TanhCorrection::RLKIT).action);
                    (s_k, a_k, ap, z_k)
                };
                let mix = uniform_noise(rows, 1, rng, &dev);
                let a_int = ap_k.clone().add(a_k.clone().sub(ap_k.clone()).mul(mix));
                let c = &self.model.dual;
                let c_b = c.forward(cat(vec![s_k.clone(), a_k, z_k.clone()]));
                let c_p = c.forward(cat(vec![s_k.clone(), ap_k, z_k.clone()]));
                let c_int = c.forward(cat(vec![s_k, a_int, z_k]));
                let loss = kl_dual_estimate(c_b, c_p)
                    .mean()
                    .neg()
                    .add(output_penalty(c_int, cfg.brac.penalty_weight));
                if want_stats {
                    dual_loss_value = Some(scalar(loss.clone().inner()));
                }
                let grads = GradientsParams::from_grads(loss.backward(), &self.model.dual);
                self.model.dual = self.optim.step(cfg.brac.c_lr, self.model.dual.clone(), grads);
            }
        }

        // 5. D̂ for the policy with the updated c, through ã only.
        let div = cfg.brac.use_brac.then(|| {
            let c = self.model.dual.clone().no_grad();
            let c_b = c.forward(cat(vec![obs.clone(), actions.clone(), z_sg.clone()]));
            let c_p = c.forward(cat(vec![obs.clone(), sample.action.clone(), z_sg.clone()]));
            kl_dual_estimate(c_b, c_p)
        });

        // 6. V target V̄(s', z') without gradient (value penalty off in every config, docs/paper-vs-code.md §6.14);
        //    z' is the task's z, or the belief after the transition.
        let v_next = self.v_target.forward(cat(vec![next_obs, step_z.z_next.clone()]));

        // 7–10. The method's auxiliary updates and encoder loss (CSRO: q_ψ step, λ·minMI, 10·DML).
        let enc = match (self.method.representation(), &step_z.task) {
            (Representation::Task(encoder), Some((encoded, ctx))) => {
                encoder.encoder_loss(encoded, ctx, &task_ids, &mut self.optim, want_stats)
            }
            _ => EncoderLoss::default(),
        };

        // 11. Q step on y = ρr + (1 − d)γV̄(s', z); Q sees z itself only with allow_backward_z.
        //     One backward of (Q loss + encoder loss) gives Q1/Q2 their Bellman gradients and the
        //     encoder its own (plus the Bellman one when z is not detached); then Q1, Q2, encoder.
        let rewards = f32_tensor(batch.rewards.clone(), [rows, 1], &plain);
        let terminals = f32_tensor(batch.terminals.clone(), [rows, 1], &plain);
        let y = q_target(rewards, terminals, v_next, cfg.reward_scale, cfg.discount);
        let z_q = if cfg.allow_backward_z { step_z.z_b.clone() } else { z_sg.clone() };
        let (q1, q2) = self.model.critics.forward(cat(vec![obs.clone(), actions.clone(), z_q]));
        let y = Tensor::from_inner(y);
        let qf_loss = twin_q_loss(q1.clone(), q2, y);
        let qf_loss_value = want_stats.then(|| scalar(qf_loss.clone().inner()));
        let q_predictions = want_stats.then(|| Summary::of(&host(q1.inner())));
        let total = match enc.loss {
            Some(l) => qf_loss.add(l),
            None => qf_loss,
        };
        let mut grads = total.backward();
        let critic_grads = GradientsParams::from_module(&mut grads, &self.model.critics);
        self.model.critics = self.optim.step(cfg.qf_lr, self.model.critics.clone(), critic_grads);
        if let Representation::Task(encoder) = self.method.representation() {
            encoder.step_encoder(&mut grads, &mut self.optim);
        }

        // 12. Q_new = min(Q1, Q2)(s, ã, sg z) with the updated Q networks.
        let (n1, n2) = self.model.critics.clone().no_grad().forward(cat(vec![
            obs.clone(),
            sample.action.clone(),
            z_sg.clone(),
        ]));
        let q_new = n1.min_pair(n2);

        // 13. V step on MSE(V(s, sg z), sg(Q_new − log π)); 14. policy step on
        //     log π − Q_new (+ sg α·D̂) + 1e-3·mean(μ²) + 1e-3·mean(log σ²). The two losses share no
        //     parameters, so one backward serves both; the soft update of V̄ follows the V step.
        let v_pred = self.model.v.forward(cat(vec![obs, z_sg]));
        let vf_loss = v_loss(v_pred.clone(), q_new.clone(), sample.log_prob.clone(), cfg.max_entropy);
        let alpha = read_alpha(self.alpha_raw, cfg.brac.alpha_max);
        let policy_loss = policy_loss(
            sample.log_prob.clone(),
            q_new,
            div.clone().map(|d| (d, alpha)),
            cfg.max_entropy,
            dist.mean.clone(),
            dist.log_std.clone(),
            cfg.policy_mean_reg_weight,
            cfg.policy_std_reg_weight,
        );
        let stats_values = want_stats.then(|| {
            (
                scalar(vf_loss.clone().inner()),
                scalar(policy_loss.clone().inner()),
                Summary::of(&host(v_pred.inner())),
                Summary::of(&host(sample.log_prob.clone().inner())),
                Summary::of(&host(dist.mean.clone().inner())),
                Summary::of(&host(dist.log_std.clone().inner())),
            )
        });
        let mut grads = vf_loss.add(policy_loss).backward();
        let v_grads = GradientsParams::from_module(&mut grads, &self.model.v);
        let policy_grads = GradientsParams::from_module(&mut grads, &self.model.policy);
        self.model.v = self.optim.step(cfg.vf_lr, self.model.v.clone(), v_grads);
        self.v_target = soft_update(self.v_target.clone(), &self.model.v, cfg.soft_target_tau);
        self.model.policy = self.optim.step(cfg.policy_lr, self.model.policy.clone(), policy_grads);

        // 15. α ← α + α_lr·mean(D̂ − target), raw (clipped only when read).
        let div_values = div.map(|d| host(d.inner()));
        if let Some(d) = &div_values {
            let mean = d.iter().map(|&v| f64::from(v)).sum::<f64>() / d.len() as f64;
            self.alpha_raw += cfg.brac.alpha_lr * (mean - cfg.brac.target_divergence);
        }
        self.steps += 1;

        let (vf_loss, policy_loss, v_predictions, log_pis, policy_mu, policy_log_std) = stats_values?;
        // The first task's per-row representation: its context embeddings, or its SAC rows' z.
        let (first, n, l) = match &step_z.task {
            Some((encoded, _)) => (
                encoded.embeddings.clone().inner().narrow(0, 0, n).narrow(1, 0, cfg.latent_size),
                n,
                cfg.latent_size,
            ),
            None => (step_z.z_sg.clone().inner().narrow(0, 0, b), b, zw),
        };
        let first = host(first);
        let z_mean_train: Vec<f32> =
            (0..l).map(|j| (0..n).map(|i| first[i * l + j]).sum::<f32>() / n as f32).collect();
        let z_variance_train = (0..l)
            .map(|j| {
                let m = f64::from(z_mean_train[j]);
                let ss: f64 = (0..n)
                    .map(|i| {
                        let d = f64::from(first[i * l + j]) - m;
                        d * d
                    })
                    .sum();
                (ss / (n.max(2) - 1) as f64).sqrt()
            })
            .sum::<f64>()
            / l as f64;
        Some(StepStats {
            z_mean_train,
            z_variance_train,
            task_idx: task_ids[0],
            method_losses: Logged(
                self.spec
                    .logs
                    .iter()
                    .map(|l| {
                        (l.key.to_owned(), enc.logged.iter().find(|(k, _)| *k == l.key).map(|(_, v)| *v))
                    })
                    .collect(),
            ),
            qf_loss: qf_loss_value.expect("computed with the stats"),
            vf_loss,
            policy_loss,
            dual_critic_loss: dual_loss_value,
            q_predictions: q_predictions.expect("computed with the stats"),
            v_predictions,
            log_pis,
            policy_mu,
            policy_log_std,
            alpha,
            div_estimate: div_values.map(|d| Summary::of(&d)),
        })
    }
}

/// A trained agent for the test protocols (docs/backbone.md §3.2 `infer_posterior`, docs/protocols.md §4.1): the method's z
/// inference, prior z = 0, actions from the tanh-Gaussian policy on `[s, z]`.
pub struct EvalPolicy {
    inference: Box<dyn TaskInference>,
    policy: Mlp,
    layout: ContextLayout,
    latent: usize,
}

impl MetaPolicy for EvalPolicy {
    fn context_layout(&self) -> ContextLayout {
        self.layout
    }

    fn latent_dim(&self) -> usize {
        self.latent
    }

    fn prior(&self, rng: &mut dyn RngCore) -> Vec<f32> {
        self.inference.prior(rng)
    }

    fn infer(&self, context: &[f32], rng: &mut dyn RngCore) -> Vec<f32> {
        self.inference.infer(context, rng)
    }

    fn samples_z(&self) -> bool {
        self.inference.samples_z()
    }

    fn belief_filter(&self) -> Option<&dyn BeliefFilter> {
        self.inference.belief_filter()
    }

    fn act(&self, obs: &[f64], z: &[f32], deterministic: bool, rng: &mut dyn RngCore) -> Vec<f64> {
        let mut row: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        row.extend_from_slice(z);
        let x = f32_tensor(row, [1, obs.len() + z.len()], &Device::flex());
        TanhGaussian::from_output(self.policy.forward(x), LogStdBound::CSRO).host_actions(deterministic, rng)
    }
}
