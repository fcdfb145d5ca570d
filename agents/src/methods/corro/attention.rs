//! CORRO's softmax-attention pooling (its `SelfAttnEncoder`; docs/corro.md): a task's z is `Σ_n softmax_n(w·e_n + b) e_n` over the unit
//! embeddings e_n of its context, instead of their mean. The score layer is trained by the
//! critic loss (Q1/Q2 see the un-detached z), while the encoder stays frozen.

use burn::tensor::Tensor;
use rand::RngCore;

use super::super::{TaskInference, context_rows};
use crate::nn::{Mlp, host, l2_normalise, ops};

/// z per task from embeddings `[T·N, L]` (N rows per task, in task order) with the score layer
/// `score` (`L → 1`): the softmax over each task's rows weighs its embeddings.
pub fn attend(score: &Mlp, embeddings: Tensor<2>, tasks: usize) -> Tensor<2> {
    let [rows, latent] = embeddings.dims();
    let per_task = rows / tasks;
    let s = score.forward(embeddings.clone()).reshape([tasks, per_task]);
    let w = ops::exp(s.clone().sub(s.max_dim(1).detach()));
    let w = w.clone().div(w.sum_dim(1));
    embeddings
        .reshape([tasks, per_task, latent])
        .mul(w.reshape([tasks, per_task, 1]))
        .sum_dim(1)
        .reshape([tasks, latent])
}

/// Test-time z with attention pooling: unit embeddings of the frozen encoder, weighed by the
/// trained score layer; the prior is 0, as for the mean.
#[derive(Debug, Clone)]
pub struct AttentionEncoder {
    encoder: Mlp,
    score: Mlp,
}

impl AttentionEncoder {
    /// Inference with `encoder` and `score` (plain device).
    pub fn new(encoder: Mlp, score: Mlp) -> Self {
        Self { encoder, score }
    }
}

impl TaskInference for AttentionEncoder {
    fn prior(&self, _rng: &mut dyn RngCore) -> Vec<f32> {
        vec![0.0; self.score.input_dim()]
    }

    fn infer(&self, context: &[f32], _rng: &mut dyn RngCore) -> Vec<f32> {
        let x = context_rows(&self.encoder, context);
        host(attend(&self.score, l2_normalise(self.encoder.forward(x)), 1))
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::Device;

    use super::*;
    use crate::nn::{MlpConfig, MlpInit, f32_tensor};
    use omrl_sim::seeding::stream;

    #[test]
    fn z_is_a_convex_combination_of_each_tasks_rows() {
        let device = Device::flex();
        let score = MlpConfig::new(2, &[], 1).init(MlpInit::RLKIT, &mut stream(0, &["attn"]), &device);
        // Task 0: two different rows; task 1: the same row twice.
        let e = f32_tensor(vec![1.0, 0.0, 0.0, 1.0, 0.6, 0.8, 0.6, 0.8], [4, 2], &device);
        let z = host(attend(&score, e, 2));
        assert!(z[0] > 0.0 && z[1] > 0.0 && (z[0] + z[1] - 1.0).abs() < 1e-6, "{z:?}");
        assert!((z[2] - 0.6).abs() < 1e-6 && (z[3] - 0.8).abs() < 1e-6, "{z:?}");
    }

    #[test]
    fn the_score_layer_gets_the_gradient_of_a_loss_on_z() {
        use burn::optim::GradientsParams;
        let device = Device::flex().autodiff();
        let score = MlpConfig::new(2, &[], 1).init(MlpInit::RLKIT, &mut stream(0, &["attn"]), &device);
        let e = Tensor::from_inner(f32_tensor(vec![1.0, 0.0, 0.0, 1.0], [2, 2], &device.clone().inner()));
        let loss = attend(&score, e, 1).narrow(1, 0, 1).sum();
        let mut grads = loss.backward();
        let g = GradientsParams::from_module(&mut grads, &score);
        assert_eq!(g.len(), 2, "the weight and the bias have gradients");
    }
}
