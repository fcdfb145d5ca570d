//! Timing of training steps on synthetic data of a family's shape, for `omrl bench csro`
//! (issue 3's speed goals: the paper's point-robot and cheetah-vel configs).

use std::time::Instant;

use rand::Rng;

use super::{ContextLayout, MetaConfig, MetaLearner, TaskBuffer};
use crate::methods::MethodSpec;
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
