//! CORRO's pre-training losses (docs/methods.md §3.2, §3.3): the transition-level InfoNCE and the
//! negative generator's CVAE loss.

use burn::tensor::Tensor;

use crate::nn::ops;

/// InfoNCE with target index 0 (`contrastive_loss`, docs/methods.md §3.2): for query `q_i`, key `k_i` and its
/// negatives `n_i1 … n_iK`, the cross-entropy of `[q·k, q·n_1, …, q·n_K] / τ` at the key,
/// averaged over queries. `queries` and `keys` are `[Q, L]`, `negatives` `[Q·K, L]` query-major.
pub fn info_nce(queries: Tensor<2>, keys: Tensor<2>, negatives: Tensor<2>, temperature: f64) -> Tensor<1> {
    let [q, l] = queries.dims();
    let k = negatives.dims()[0] / q;
    let positive = queries.clone().mul(keys).sum_dim(1).div_scalar(temperature);
    let negative = queries
        .unsqueeze_dim::<3>(1)
        .mul(negatives.reshape([q, k, l]))
        .sum_dim(2)
        .reshape([q, k])
        .div_scalar(temperature);
    let logits = Tensor::cat(vec![positive.clone(), negative], 1);
    let max = logits.clone().max_dim(1).detach();
    let log_sum_exp = ops::log(ops::exp(logits.sub(max.clone())).sum_dim(1)).add(max);
    log_sum_exp.sub(positive).mean()
}

/// The CVAE's loss (docs/methods.md §3.3): `β·mean_rows Σ_dims KL(N(μ, e^logvar) ‖ N(0, I)) + MSE(ŝ', s') +
/// MSE(r̂, r)`, each MSE a mean over its elements as `F.mse_loss` takes it.
pub fn cvae_loss(
    mean: Tensor<2>,
    logvar: Tensor<2>,
    predicted: (Tensor<2>, Tensor<2>),
    target: (Tensor<2>, Tensor<2>),
    beta: f64,
) -> Tensor<1> {
    let rows = mean.dims()[0] as f64;
    let kl =
        logvar.clone().add_scalar(1.0).sub(mean.square()).sub(ops::exp(logvar)).sum().mul_scalar(-0.5 / rows);
    let state = predicted.0.sub(target.0).square().mean();
    let reward = predicted.1.sub(target.1).square().mean();
    kl.mul_scalar(beta).add(state).add(reward)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance
mod tests {
    use super::*;
    use burn::tensor::{DType, Device, TensorData};

    fn t2(v: &[f64], rows: usize, cols: usize, device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [rows, cols]), (device, DType::F64))
    }

    fn scalar(x: Tensor<1>) -> f64 {
        x.into_data().convert::<f64>().try_to_vec::<f64>().unwrap()[0]
    }

    #[test]
    fn info_nce_matches_a_hand_value() {
        // One query q = (1, 0), key (1, 0), negatives (0, 1) and (−1, 0), τ = 0.5:
        // logits [2, 0, −2], loss = log(e² + 1 + e⁻²) − 2.
        let d = Device::flex();
        let loss = info_nce(
            t2(&[1.0, 0.0], 1, 2, &d),
            t2(&[1.0, 0.0], 1, 2, &d),
            t2(&[0.0, 1.0, -1.0, 0.0], 2, 2, &d),
            0.5,
        );
        let expect = (2f64.exp() + 1.0 + (-2f64).exp()).ln() - 2.0;
        assert!((scalar(loss) - expect).abs() < 1e-12);
    }

    #[test]
    fn info_nce_averages_queries_and_pairs_each_query_with_its_own_negatives() {
        // Query 0's negatives equal its key (loss ln 3); query 1's are orthogonal to it.
        let d = Device::flex();
        let q = t2(&[1.0, 0.0, 0.0, 1.0], 2, 2, &d);
        let n = t2(&[1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0], 4, 2, &d);
        let loss = scalar(info_nce(q.clone(), q, n, 1.0));
        let second = (1f64.exp() + 2.0).ln() - 1.0;
        assert!((loss - (3f64.ln() + second) / 2.0).abs() < 1e-12, "{loss}");
    }

    #[test]
    fn cvae_loss_matches_a_hand_value() {
        // Row 1: μ = (1, 0), logvar = (0, ln 2): KL = ½(1 + 0 + (2 − 1 − ln 2)) = ½(2 − ln 2).
        // Row 2: μ = 0, logvar = 0: KL = 0. Mean KL = (2 − ln 2)/4.
        let d = Device::flex();
        let ln2 = 2f64.ln();
        let loss = cvae_loss(
            t2(&[1.0, 0.0, 0.0, 0.0], 2, 2, &d),
            t2(&[0.0, ln2, 0.0, 0.0], 2, 2, &d),
            (t2(&[1.0, 2.0], 2, 1, &d), t2(&[0.0, 0.0], 2, 1, &d)),
            (t2(&[0.0, 2.0], 2, 1, &d), t2(&[3.0, 1.0], 2, 1, &d)),
            0.2,
        );
        let expect = 0.2 * (2.0 - ln2) / 4.0 + 0.5 + 5.0;
        assert!((scalar(loss) - expect).abs() < 1e-12);
    }
}
