//! Timing of SAC updates, for `omrl bench` and for comparing against the reference's 164 ms per
//! update (docs/anchors.md §PyTorch CSRO).

use std::time::{Duration, Instant};

use omrl_sim::seeding::stream;
use rand::Rng;

use super::agent::SacAgent;
use super::buffer::ReplayBuffer;
use super::config::SacConfig;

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

/// Times `iters` SAC updates of `cfg` on `obs_dim`/`action_dim`-sized random transitions
/// (a buffer of `2·batch_size` of them), after two warm-up updates, on the current rayon pool.
/// Deterministic inputs (fixed seed 0), so runs are comparable.
pub fn bench_update(cfg: &SacConfig, obs_dim: usize, action_dim: usize, iters: usize) -> UpdateBench {
    let mut rng = stream(0, &["bench", "sac-update"]);
    let mut buffer = ReplayBuffer::new(obs_dim, action_dim, 2 * cfg.batch_size);
    let draw =
        |n: usize, rng: &mut _| -> Vec<f64> { (0..n).map(|_| Rng::random_range(rng, -1.0..1.0)).collect() };
    for _ in 0..2 * cfg.batch_size {
        let (o, a, r, o2) =
            (draw(obs_dim, &mut rng), draw(action_dim, &mut rng), draw(1, &mut rng), draw(obs_dim, &mut rng));
        buffer.push(&o, &a, r[0], &o2, false, false);
    }
    let mut agent = SacAgent::new(cfg, obs_dim, action_dim, &mut rng);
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
    fn bench_runs_on_a_tiny_config() {
        let r = bench_update(&SacConfig::ci(), 2, 2, 2);
        assert_eq!(r.iters, 2);
        assert!(r.per_update > Duration::ZERO && r.gflops() > 0.0);
    }
}
