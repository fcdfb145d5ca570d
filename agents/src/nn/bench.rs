//! Timing of one dense-network training step, for `omrl bench mlp` and the side-by-side
//! comparison with PyTorch (docs/anchors.md §Dense layers): an MLP's forward on a batch, an MSE
//! loss against a fixed target, the backward and one Adam step.

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::Device;
use omrl_sim::seeding::stream;
use rand::Rng;

use super::{MlpConfig, MlpInit, f32_tensor};

/// Wall times of [`bench_mlp_step`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MlpStepBench {
    /// Steps timed (after two warm-up steps).
    pub steps: usize,
    /// Mean seconds per step.
    pub mean_s: f64,
    /// Fastest step, seconds.
    pub min_s: f64,
    /// Matrix-multiply FLOPs of one step: forward, weight gradients and hidden input gradients.
    pub flops: f64,
}

/// Times `steps` Adam steps (lr 1e-3) of a ReLU MLP `widths[0] → … → widths[last]` on a fixed
/// random batch of `batch` rows and an MSE loss to a fixed random target, on the current rayon
/// pool. Inputs are drawn from seed 0, so runs are comparable.
///
/// # Panics
/// If `widths` has fewer than two entries.
pub fn bench_mlp_step(widths: &[usize], batch: usize, steps: usize) -> MlpStepBench {
    assert!(widths.len() >= 2, "an MLP needs an input and an output width");
    let device = Device::flex().autodiff();
    let mut rng = stream(0, &["bench", "mlp"]);
    let (input, output) = (widths[0], widths[widths.len() - 1]);
    let mut draw = |n: usize| (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>();
    let x = f32_tensor(draw(batch * input), [batch, input], &device);
    let y = f32_tensor(draw(batch * output), [batch, output], &device);
    let mut mlp = MlpConfig::new(input, &widths[1..widths.len() - 1], output).init(
        MlpInit::RLKIT,
        &mut stream(0, &["bench", "mlp-init"]),
        &device,
    );
    let mut optim = AdamConfig::new().init();
    let mut times = Vec::with_capacity(steps);
    for s in 0..steps + 2 {
        let start = Instant::now();
        let loss = mlp.forward(x.clone()).sub(y.clone()).square().mean();
        let grads = GradientsParams::from_grads(loss.backward(), &mlp);
        mlp = optim.step(1e-3, mlp, grads);
        if s >= 2 {
            times.push(start.elapsed().as_secs_f64());
        }
    }
    let products: f64 = widths.windows(2).map(|w| 2.0 * (batch * w[0] * w[1]) as f64).sum();
    let first = 2.0 * (batch * widths[0] * widths[1]) as f64;
    MlpStepBench {
        steps,
        mean_s: times.iter().sum::<f64>() / steps.max(1) as f64,
        min_s: times.iter().copied().fold(f64::INFINITY, f64::min),
        flops: 3.0 * products - first,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flops_count_forward_weight_and_hidden_input_gradients() {
        let b = bench_mlp_step(&[3, 4, 2], 5, 1);
        // Forward 2·5·(12 + 8); weight gradients the same; input gradient of the hidden layer only.
        assert_eq!(b.flops, 3.0 * 2.0 * 5.0 * 20.0 - 2.0 * 5.0 * 12.0);
        assert!(b.min_s > 0.0 && b.mean_s >= b.min_s);
    }
}
