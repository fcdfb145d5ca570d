//! Timing of training steps on synthetic data of a family's shape, for `omrl bench csro`
//! (issue 3's speed goals: the paper's point-robot and cheetah-vel configs).

use std::time::Instant;

use rand::Rng;

use super::{ContextLayout, MetaConfig, MetaLearner, MethodSpec, TaskBuffer};
use omrl_sim::seeding::stream;

/// Per-step wall times of a CSRO benchmark.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StepBench {
    /// Steps timed (after the warm-up steps).
    pub steps: usize,
    /// Mean seconds per training step.
    pub mean_s: f64,
    /// Fastest step, seconds.
    pub min_s: f64,
}

/// `tasks` synthetic task buffers of `per_task` random transitions in `layout`'s dimensions.
pub fn synthetic_buffers(
    layout: &ContextLayout,
    tasks: usize,
    per_task: usize,
    seed: u64,
) -> Vec<TaskBuffer> {
    let mut rng = stream(seed, &["bench", "synthetic-data"]);
    (0..tasks)
        .map(|_| {
            let mut b = TaskBuffer::new(layout.obs_dim, layout.action_dim);
            for k in 0..per_task {
                let s: Vec<f32> = (0..layout.obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                let a: Vec<f32> = (0..layout.action_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                let next: Vec<f32> = s.iter().map(|x| x + rng.random_range(-0.1..0.1)).collect();
                b.push(&s, &a, rng.random_range(-1.0..0.0), &next, k % 200 == 199);
            }
            b
        })
        .collect()
}

/// Times `steps` training steps of `method` with `cfg` on `train` after `warmup` untimed ones.
pub fn bench_steps(
    method: &'static MethodSpec,
    cfg: &MetaConfig,
    layout: ContextLayout,
    train: &[TaskBuffer],
    warmup: usize,
    steps: usize,
) -> StepBench {
    let mut learner = MetaLearner::new(method, cfg, layout, &mut stream(0, &["bench", "init"]));
    let mut times = Vec::with_capacity(steps);
    for s in 0..warmup + steps {
        let mut rng = stream(0, &["bench", "step", &s.to_string()]);
        let start = Instant::now();
        learner.train_step(train, &mut rng, false);
        if s >= warmup {
            times.push(start.elapsed().as_secs_f64());
        }
    }
    StepBench {
        steps,
        mean_s: times.iter().sum::<f64>() / steps.max(1) as f64,
        min_s: times.iter().copied().fold(f64::INFINITY, f64::min),
    }
}

/// Matmul FLOPs of an MLP `widths[0] → … → widths[last]` on `rows` rows: forward, and backward
/// with and without weight gradients (the input gradient of the first layer is skipped when
/// the input is data).
struct MlpFlops {
    forward: f64,
}

impl MlpFlops {
    fn new(widths: &[usize], rows: usize) -> Self {
        Self { forward: 2.0 * rows as f64 * widths.windows(2).map(|w| (w[0] * w[1]) as f64).sum::<f64>() }
    }

    /// Forward plus a backward that computes weight gradients (data input: no input gradient of
    /// the first layer, approximated by a full input-gradient pass).
    fn trained(&self) -> f64 {
        3.0 * self.forward
    }

    /// Forward plus a backward through the network to its input only (frozen weights).
    fn through(&self) -> f64 {
        2.0 * self.forward
    }
}

/// Matmul FLOPs of one [`MetaLearner::train_step`] of CSRO with `cfg` and `layout`
/// (docs/backbone.md §3.3), with its CLUB network q_ψ when `use_club`, counting each network pass
/// the step makes: an upper bound within a few percent (first-layer input gradients are counted).
pub fn csro_step_flops(cfg: &MetaConfig, layout: &ContextLayout, use_club: bool) -> f64 {
    let (o, a, l) = (layout.obs_dim, layout.action_dim, cfg.latent_size);
    let (tn, tb) = (cfg.meta_batch * cfg.embedding_batch_size, cfg.meta_batch * cfg.batch_size);
    let widths = |input: usize, hidden: usize, out: usize| {
        std::iter::once(input)
            .chain(std::iter::repeat_n(hidden, cfg.hidden_layers))
            .chain([out])
            .collect::<Vec<_>>()
    };
    let encoder = MlpFlops::new(&widths(layout.width(), cfg.encoder_size, l), tn);
    let club = MlpFlops::new(&widths(o + a, cfg.encoder_size, 2 * l), tn);
    let q = MlpFlops::new(&widths(o + a + l, cfg.net_size, 1), tb);
    let v = MlpFlops::new(&widths(o + l, cfg.net_size, 1), tb);
    let policy = MlpFlops::new(&widths(o + l, cfg.net_size, 2 * a), tb);
    let mut total = encoder.trained() + policy.trained() + 2.0 * q.trained() + v.forward + 2.0 * q.through();
    total += v.trained();
    if use_club {
        total += club.trained() + club.forward;
    }
    if cfg.brac.use_brac {
        let c = &q;
        total += cfg.brac.c_iter as f64 * 3.0 * c.trained() + (cfg.brac.c_iter - 1) as f64 * policy.forward;
        total += c.forward + c.through();
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_flops_count_each_network_pass() {
        let mut cfg = MetaConfig::reference("point-robot").unwrap();
        cfg.hidden_layers = 1;
        (cfg.meta_batch, cfg.batch_size, cfg.embedding_batch_size) = (1, 1, 1);
        (cfg.latent_size, cfg.net_size, cfg.encoder_size) = (1, 1, 1);
        let layout = ContextLayout { obs_dim: 1, action_dim: 1, with_next_obs: false };
        // One row, width-1 hidden layers: encoder 3→1→1, Q 3→1→1, V 2→1→1, policy 2→1→2.
        let (enc, q, v, pi) = (2.0 * 4.0, 2.0 * 4.0, 2.0 * 3.0, 2.0 * 4.0);
        let expect = 3.0 * enc + 3.0 * pi + 2.0 * 3.0 * q + v + 2.0 * 2.0 * q + 3.0 * v;
        assert_eq!(csro_step_flops(&cfg, &layout, false), expect);
        let club = 2.0 * (2.0 + 2.0);
        assert_eq!(csro_step_flops(&cfg, &layout, true), expect + 4.0 * club);
    }
}
