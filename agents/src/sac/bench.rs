//! Timing of SAC updates, for `omrl bench` and for comparing against the reference's 164 ms per
//! update (docs/anchors.md §PyTorch CSRO).

use std::time::{Duration, Instant};

use burn::tensor::Device;
use omrl_sim::seeding::{StreamRng, stream};
use rand::Rng;

use super::agent::{SacAgent, UpdateStats};
use super::buffer::{Batch, ReplayBuffer};
use super::config::{ADAM_EPS, SacConfig};
use crate::nn::{LayerWeights, host, normal_noise};

/// The result of [`bench_update`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateBench {
    /// Updates timed (after two untimed warm-up updates).
    pub iters: usize,
    /// Mean wall time of one update.
    pub per_update: Duration,
    /// Matrix-multiply FLOPs of one update ([`update_flops`]).
    pub flops: f64,
}

impl UpdateBench {
    /// Achieved matmul throughput, GFLOP/s.
    pub fn gflops(&self) -> f64 {
        self.flops / self.per_update.as_secs_f64() / 1e9
    }
}

/// The fixed inputs of [`bench_update`] and [`trace_updates`]: a buffer of `2·batch_size` random
/// transitions, a fresh agent, and the RNG that drew them (seed 0), which the updates go on with.
fn update_setup(cfg: &SacConfig, obs_dim: usize, action_dim: usize) -> (ReplayBuffer, SacAgent, StreamRng) {
    let mut rng = stream(0, &["bench", "sac-update"]);
    let mut buffer = ReplayBuffer::new(obs_dim, action_dim, 2 * cfg.batch_size);
    let draw =
        |n: usize, rng: &mut _| -> Vec<f64> { (0..n).map(|_| Rng::random_range(rng, -1.0..1.0)).collect() };
    for _ in 0..2 * cfg.batch_size {
        let (o, a, r, o2) =
            (draw(obs_dim, &mut rng), draw(action_dim, &mut rng), draw(1, &mut rng), draw(obs_dim, &mut rng));
        buffer.push(&o, &a, r[0], &o2, false, false);
    }
    let agent = SacAgent::new(cfg, obs_dim, action_dim, &mut rng);
    (buffer, agent, rng)
}

/// Times `iters` SAC updates of `cfg` on `obs_dim`/`action_dim`-sized random transitions
/// (a buffer of `2·batch_size` of them), after two warm-up updates, on the current rayon pool.
/// Deterministic inputs (fixed seed 0), so runs are comparable.
pub fn bench_update(cfg: &SacConfig, obs_dim: usize, action_dim: usize, iters: usize) -> UpdateBench {
    let (buffer, mut agent, mut rng) = update_setup(cfg, obs_dim, action_dim);
    for _ in 0..2 {
        agent.update(&buffer, &mut rng);
    }
    let start = Instant::now();
    for _ in 0..iters {
        agent.update(&buffer, &mut rng);
    }
    let per_update = start.elapsed() / iters.max(1) as u32;
    UpdateBench { iters, per_update, flops: update_flops(cfg, obs_dim, action_dim) }
}

/// Every network of a [`SacAgent`], each layer's weights `[input, output]` and bias.
#[derive(Debug, Clone, PartialEq)]
pub struct SacWeights {
    /// The actor.
    pub actor: Vec<LayerWeights>,
    /// The first and second critics.
    pub critics: [Vec<LayerWeights>; 2],
    /// Their target copies.
    pub targets: [Vec<LayerWeights>; 2],
}

impl SacWeights {
    fn of(agent: &SacAgent) -> Self {
        let (c, t) = (agent.critic(), agent.critic_target());
        Self {
            actor: agent.actor().host_weights(),
            critics: [c.q1.host_weights(), c.q2.host_weights()],
            targets: [t.q1.host_weights(), t.q2.host_weights()],
        }
    }
}

/// What one update of [`trace_updates`] drew from its RNG and logged.
#[derive(Debug, Clone)]
pub struct SacStepTrace {
    /// The minibatch.
    pub batch: Batch,
    /// The noise `[B, A]` of the target actions `a' ~ π(s')`.
    pub target_noise: Vec<f32>,
    /// The noise `[B, A]` of the actor loss's actions, when the update stepped the actor.
    pub actor_noise: Option<Vec<f32>>,
    /// What the update logged.
    pub stats: UpdateStats,
}

/// The numbers of [`trace_updates`]: what another implementation needs to repeat the updates
/// and compare.
#[derive(Debug, Clone)]
pub struct SacUpdateTrace {
    /// The networks before the first update.
    pub initial: SacWeights,
    /// `log α` before the first update.
    pub log_alpha: f64,
    /// The ε every Adam step of the agent adds to the second moment's square root.
    pub adam_epsilon: f64,
    /// Each update's draws and logs, in order.
    pub steps: Vec<SacStepTrace>,
    /// The networks after the last update.
    pub trained: SacWeights,
}

/// `steps` updates from the inputs of [`bench_update`] (without its warm-up), untimed, with what
/// each drew and logged. The draws are found by replaying the update's RNG use on a copy of the
/// RNG, in the order [`SacAgent::update`] documents; the copy must then be where the update left
/// the RNG (checked), so the recorded batch and noise are the ones the update used.
pub fn trace_updates(cfg: &SacConfig, obs_dim: usize, action_dim: usize, steps: usize) -> SacUpdateTrace {
    let (buffer, mut agent, mut rng) = update_setup(cfg, obs_dim, action_dim);
    let (initial, log_alpha) = (SacWeights::of(&agent), agent.log_alpha());
    let device = Device::flex();
    let steps = (0..steps)
        .map(|_| {
            let actor_steps = agent.updates().is_multiple_of(cfg.actor_update_frequency);
            let mut replay = rng.clone();
            let batch = buffer.sample(cfg.batch_size, &mut replay);
            let mut noise = || host(normal_noise(cfg.batch_size, action_dim, &mut replay, &device));
            let target_noise = noise();
            let actor_noise = actor_steps.then(noise);
            let stats = agent.update(&buffer, &mut rng);
            assert!(replay == rng, "the trace replays the update's draws in the update's order");
            SacStepTrace { batch, target_noise, actor_noise, stats }
        })
        .collect();
    SacUpdateTrace { initial, log_alpha, adam_epsilon: ADAM_EPS, steps, trained: SacWeights::of(&agent) }
}

/// Matrix-multiply FLOPs (2 per multiply-add) of one SAC update with actor and target updates,
/// counting only the products the update needs: target actor + twin target critics forward;
/// twin critics forward, weight gradients and hidden input gradients; actor forward, weight and
/// hidden input gradients; twin critics forward and input gradients (no weight gradients) for
/// the actor loss. Elementwise work and the optimiser are not counted.
pub fn update_flops(cfg: &SacConfig, obs_dim: usize, action_dim: usize) -> f64 {
    let b = cfg.batch_size as f64;
    let layers = |input: usize, output: usize| -> Vec<f64> {
        let widths: Vec<usize> = std::iter::once(input)
            .chain(std::iter::repeat_n(cfg.hidden_dim, cfg.hidden_depth))
            .chain([output])
            .collect();
        widths.windows(2).map(|w| 2.0 * b * w[0] as f64 * w[1] as f64).collect()
    };
    let actor = layers(obs_dim, 2 * action_dim);
    let q = layers(obs_dim + action_dim, 1);
    let fwd = |l: &[f64]| l.iter().sum::<f64>();
    let hidden_input_grads = |l: &[f64]| l[1..].iter().sum::<f64>();
    let target = fwd(&actor) + 2.0 * fwd(&q);
    let critic = 2.0 * (2.0 * fwd(&q) + hidden_input_grads(&q));
    let actor_step = 2.0 * fwd(&actor) + hidden_input_grads(&actor) + 2.0 * 2.0 * fwd(&q);
    target + critic + actor_step
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_update_is_sixteen_big_products() {
        // 16 products of [1024 × 1024] · [1024 × 1024] dominate; the thin layers add ~0.6%.
        let big = 2.0 * 1024.0 * 1024.0 * 1024.0;
        let f = update_flops(&SacConfig::paper(), 2, 2);
        assert!(f / big > 16.0 && f / big < 16.2, "{}", f / big);
    }

    #[test]
    fn a_trace_records_what_each_update_drew_and_ends_where_the_updates_do() {
        let cfg = SacConfig::ci();
        let t = trace_updates(&cfg, 3, 2, 2);
        assert_eq!(t.steps.len(), 2);
        let step = &t.steps[0];
        assert_eq!((step.batch.size, step.batch.obs.len()), (cfg.batch_size, 3 * cfg.batch_size));
        assert_eq!(step.target_noise.len(), 2 * cfg.batch_size);
        assert_eq!(step.actor_noise.as_ref().map(Vec::len), Some(2 * cfg.batch_size));
        assert_ne!(step.target_noise, t.steps[1].target_noise);
        // The same updates, not traced, end with the same networks.
        let (buffer, mut agent, mut rng) = update_setup(&cfg, 3, 2);
        let stats: Vec<_> = (0..2).map(|_| agent.update(&buffer, &mut rng)).collect();
        assert_eq!(SacWeights::of(&agent), t.trained);
        assert_eq!(stats, t.steps.iter().map(|s| s.stats).collect::<Vec<_>>());
        assert_ne!(t.initial, t.trained);
        assert_eq!(t.log_alpha, omrl_kernels::math::ln(cfg.init_temperature));
    }

    #[test]
    fn bench_runs_on_a_tiny_config() {
        let r = bench_update(&SacConfig::ci(), 2, 2, 2);
        assert_eq!(r.iters, 2);
        assert!(r.per_update > Duration::ZERO && r.gflops() > 0.0);
    }
}
