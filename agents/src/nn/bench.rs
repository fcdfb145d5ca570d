//! Timing of one dense-network training step, for `omrl bench mlp` and the side-by-side
//! comparison with PyTorch (docs/anchors.md §Dense layers): an MLP's forward on a batch, an MSE
//! loss against a fixed target, the backward and one Adam step. [`trace_mlp_steps`] records the
//! same steps' data, losses and weights, so that the comparison checks PyTorch computes the same
//! numbers, not only how fast.

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor};
use omrl_sim::seeding::stream;
use rand::Rng;

use super::{LayerWeights, Mlp, MlpConfig, MlpInit, f32_tensor, host};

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

/// An Adam optimiser's settings, written out so that a trace can name them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AdamSettings {
    /// Learning rate.
    pub lr: f64,
    /// First-moment decay.
    pub beta_1: f32,
    /// Second-moment decay.
    pub beta_2: f32,
    /// Added to the second moment's square root.
    pub epsilon: f32,
}

/// The MLP step's Adam: learning rate 1e-3 and burn's defaults for the rest (which PyTorch's
/// side sets to match when it checks the numbers; its own default ε is 1e-8).
pub const MLP_STEP_ADAM: AdamSettings = AdamSettings { lr: 1e-3, beta_1: 0.9, beta_2: 0.999, epsilon: 1e-5 };

/// The fixed batch `x`, target `y` and initial network of the MLP step of `widths` at `batch`
/// rows, on the autodiff Flex device: inputs from seed 0, so runs are comparable.
fn mlp_step_setup(widths: &[usize], batch: usize) -> (Tensor<2>, Tensor<2>, Mlp) {
    assert!(widths.len() >= 2, "an MLP needs an input and an output width");
    let device = Device::flex().autodiff();
    let mut rng = stream(0, &["bench", "mlp"]);
    let (input, output) = (widths[0], widths[widths.len() - 1]);
    let mut draw = |n: usize| (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>();
    let x = f32_tensor(draw(batch * input), [batch, input], &device);
    let y = f32_tensor(draw(batch * output), [batch, output], &device);
    let mlp = MlpConfig::new(input, &widths[1..widths.len() - 1], output).init(
        MlpInit::RLKIT,
        &mut stream(0, &["bench", "mlp-init"]),
        &device,
    );
    (x, y, mlp)
}

/// `steps` Adam steps of `mlp` on the MSE loss to `y`; `after(step, loss)` sees each step's loss
/// once its update is applied. Returns the trained network.
fn mlp_steps(
    x: Tensor<2>,
    y: Tensor<2>,
    mut mlp: Mlp,
    steps: usize,
    mut after: impl FnMut(usize, Tensor<1>),
) -> Mlp {
    let AdamSettings { lr, beta_1, beta_2, epsilon } = MLP_STEP_ADAM;
    let mut optim = AdamConfig::new().with_beta_1(beta_1).with_beta_2(beta_2).with_epsilon(epsilon).init();
    for s in 0..steps {
        let loss = mlp.forward(x.clone()).sub(y.clone()).square().mean();
        let grads = GradientsParams::from_grads(loss.backward(), &mlp);
        mlp = optim.step(lr, mlp, grads);
        after(s, loss);
    }
    mlp
}

/// Times `steps` Adam steps ([`MLP_STEP_ADAM`]) of a ReLU MLP `widths[0] → … → widths[last]` on
/// a fixed random batch of `batch` rows and an MSE loss to a fixed random target, on the current
/// rayon pool.
///
/// # Panics
/// If `widths` has fewer than two entries.
pub fn bench_mlp_step(widths: &[usize], batch: usize, steps: usize) -> MlpStepBench {
    let (x, y, mlp) = mlp_step_setup(widths, batch);
    let mut times = Vec::with_capacity(steps);
    let mut start = Instant::now();
    mlp_steps(x, y, mlp, steps + 2, |s, _| {
        if s >= 2 {
            times.push(start.elapsed().as_secs_f64());
        }
        start = Instant::now();
    });
    let products: f64 = widths.windows(2).map(|w| 2.0 * (batch * w[0] * w[1]) as f64).sum();
    let first = 2.0 * (batch * widths[0] * widths[1]) as f64;
    MlpStepBench {
        steps,
        mean_s: times.iter().sum::<f64>() / steps.max(1) as f64,
        min_s: times.iter().copied().fold(f64::INFINITY, f64::min),
        flops: 3.0 * products - first,
    }
}

/// The numbers of [`trace_mlp_steps`]: what another implementation needs to repeat the steps and
/// compare.
#[derive(Debug, Clone)]
pub struct MlpStepTrace {
    /// The batch, row-major `[batch, widths[0]]`.
    pub x: Vec<f32>,
    /// The target, row-major `[batch, widths[last]]`.
    pub y: Vec<f32>,
    /// The network before the first step.
    pub initial: Vec<LayerWeights>,
    /// Each step's loss, before its update.
    pub losses: Vec<f32>,
    /// The network after the last step.
    pub trained: Vec<LayerWeights>,
}

/// The same steps as [`bench_mlp_step`], untimed, with their inputs, losses and weights.
///
/// # Panics
/// If `widths` has fewer than two entries.
pub fn trace_mlp_steps(widths: &[usize], batch: usize, steps: usize) -> MlpStepTrace {
    let (x, y, mlp) = mlp_step_setup(widths, batch);
    let (x_host, y_host, initial) = (host(x.clone()), host(y.clone()), mlp.host_weights());
    let mut losses = Vec::with_capacity(steps);
    let trained = mlp_steps(x, y, mlp, steps, |_, loss| losses.push(host(loss)[0]));
    MlpStepTrace { x: x_host, y: y_host, initial, losses, trained: trained.host_weights() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_repeats_the_timed_steps_and_its_loss_falls() {
        let t = trace_mlp_steps(&[3, 4, 2], 5, 3);
        assert_eq!((t.x.len(), t.y.len(), t.losses.len()), (15, 10, 3));
        assert_eq!(t.initial, mlp_step_setup(&[3, 4, 2], 5).2.host_weights());
        assert_ne!(t.initial, t.trained);
        assert!(t.losses[2] < t.losses[0], "{:?}", t.losses);
    }

    #[test]
    fn flops_count_forward_weight_and_hidden_input_gradients() {
        let b = bench_mlp_step(&[3, 4, 2], 5, 1);
        // Forward 2·5·(12 + 8); weight gradients the same; input gradient of the hidden layer only.
        assert_eq!(b.flops, 3.0 * 2.0 * 5.0 * 20.0 - 2.0 * 5.0 * 12.0);
        assert!(b.min_s > 0.0 && b.mean_s >= b.min_s);
    }
}
