//! UNICORN's encoder pieces (docs/methods.md §10.2, §10.3): the stochastic encoder's noisy tanh,
//! the Gaussian decoder heads' soft-clamped log-variance and negative log-likelihood, and
//! UNICORN-SUP's cross-entropy. The DML term is CSRO's ([`crate::methods::csro::losses::dml`]).

use burn::tensor::{Tensor, TensorData};

use crate::nn::ops::{self, softplus};

/// Bounds of the stochastic encoder's variance `σ² = clamp(e^logvar, 0.1, 10)`.
pub const ENCODER_VARIANCE: (f64, f64) = (0.1, 10.0);

/// Weight of the decoder heads' log-variance bound term `Σ max − Σ min` (mbrl-lib's 0.01).
pub const LOGVAR_BOUND_WEIGHT: f64 = 0.01;

/// The stochastic encoder's standard deviation `[1, L]` from its learned log-variance `[L]`:
/// `√clamp(e^logvar, 0.1, 10)`.
pub fn encoder_std(logvar: Tensor<1>) -> Tensor<2> {
    let [l] = logvar.dims();
    let (lo, hi) = ENCODER_VARIANCE;
    ops::sqrt(ops::exp(logvar).clamp(lo, hi)).reshape([1, l])
}

/// The stochastic embeddings `tanh(e + σ·ε)` of encoder outputs `e` `[n, L]`, with σ `[1, L]`
/// and noise ε `[n, L]`; z is their mean over a context.
pub fn noisy_tanh(e: Tensor<2>, std: Tensor<2>, eps: Tensor<2>) -> Tensor<2> {
    ops::tanh(e.add(eps.mul(std)))
}

/// mbrl-lib's soft clamp of a raw log-variance `[n, k]` to learned bounds `[1, k]`:
/// `lv ← max − softplus(max − lv)`, then `lv ← min + softplus(lv − min)`.
pub fn soft_clamp(logvar: Tensor<2>, min: Tensor<2>, max: Tensor<2>) -> Tensor<2> {
    let lv = max.clone().sub(softplus(max.sub(logvar)));
    min.clone().add(softplus(lv.sub(min)))
}

/// One decoder head's loss: `mean_{n,k}[(μ − y)²·e^(−lv) + lv] + 0.01·(Σ max − Σ min)`, with
/// `lv` the soft-clamped `raw_logvar` (mbrl-lib's `GaussianMLP` NLL without its ½ and constant,
/// and its bound term).
pub fn head_loss(
    mean: Tensor<2>,
    raw_logvar: Tensor<2>,
    target: Tensor<2>,
    min: Tensor<2>,
    max: Tensor<2>,
) -> Tensor<1> {
    let lv = soft_clamp(raw_logvar, min.clone(), max.clone());
    let fit = mean.sub(target).square().mul(ops::exp(lv.clone().neg()));
    let bounds = max.sum().sub(min.sum()).mul_scalar(LOGVAR_BOUND_WEIGHT);
    fit.add(lv).mean().add(bounds)
}

/// The mean cross-entropy of `logits` `[T, C]` at the class of each row (`labels`, each < C):
/// `mean_t [logsumexp_c logits_tc − logits_t,label]`, with the row maximum taken out first.
///
/// # Panics
/// If a label is not below C or there is not one label per row.
pub fn cross_entropy(logits: Tensor<2>, labels: &[usize]) -> Tensor<1> {
    let [t, c] = logits.dims();
    assert_eq!(t, labels.len(), "one label per row");
    assert!(labels.iter().all(|&k| k < c), "labels {labels:?} need more than {c} classes");
    let mut one_hot = vec![0.0f32; t * c];
    for (row, &k) in labels.iter().enumerate() {
        one_hot[row * c + k] = 1.0;
    }
    let one_hot =
        Tensor::<2>::from_data(TensorData::new(one_hot, [t, c]), (&logits.device(), logits.dtype()));
    let top = logits.clone().max_dim(1).detach();
    let shifted = logits.sub(top);
    let log_sum = ops::log(ops::exp(shifted.clone()).sum_dim(1));
    log_sum.sub(shifted.mul(one_hot).sum_dim(1)).mean()
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance
mod tests {
    use super::*;
    use burn::tensor::{DType, Device};

    fn t2(v: &[f64], rows: usize, cols: usize, device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [rows, cols]), (device, DType::F64))
    }

    fn vals<const D: usize>(x: Tensor<D>) -> Vec<f64> {
        x.into_data().convert::<f64>().try_into_vec::<f64>().unwrap()
    }

    fn softplus(x: f64) -> f64 {
        (1.0 + x.exp()).ln()
    }

    #[test]
    fn the_encoder_std_is_clamped() {
        let d = Device::flex();
        let lv = Tensor::<1>::from_data(TensorData::new(vec![0.0f64, -5.0, 5.0, 1.0], [4]), (&d, DType::F64));
        let s = vals(encoder_std(lv));
        let expect = [1.0, 0.1f64.sqrt(), 10.0f64.sqrt(), 1.0f64.exp().sqrt()];
        for (a, b) in s.iter().zip(expect) {
            assert!((a - b).abs() < 1e-12, "{s:?}");
        }
    }

    #[test]
    fn the_noisy_tanh_matches_a_hand_value() {
        let d = Device::flex();
        let e = t2(&[0.5, -1.0, 0.0, 2.0], 2, 2, &d);
        let std = t2(&[1.0, 0.5], 1, 2, &d);
        let eps = t2(&[0.2, 2.0, -1.0, -4.0], 2, 2, &d);
        let v = vals(noisy_tanh(e, std, eps));
        let expect = [0.7f64.tanh(), 0.0, (-1.0f64).tanh(), 0.0];
        for (a, b) in v.iter().zip(expect) {
            assert!((a - b).abs() < 1e-12, "{v:?}");
        }
    }

    #[test]
    fn the_soft_clamp_matches_a_hand_value() {
        let d = Device::flex();
        let (min, max) = (t2(&[-10.0, -1.0], 1, 2, &d), t2(&[0.5, 1.0], 1, 2, &d));
        let lv = vals(soft_clamp(t2(&[0.0, 3.0, -20.0, 0.2], 2, 2, &d), min, max));
        let clamp = |x: f64, lo: f64, hi: f64| {
            let y = hi - softplus(hi - x);
            lo + softplus(y - lo)
        };
        let expect =
            [clamp(0.0, -10.0, 0.5), clamp(3.0, -1.0, 1.0), clamp(-20.0, -10.0, 0.5), clamp(0.2, -1.0, 1.0)];
        for (a, b) in lv.iter().zip(expect) {
            assert!((a - b).abs() < 1e-12, "{lv:?} vs {expect:?}");
        }
        // Far inside the bounds the clamp is nearly the identity; far outside, nearly the bound.
        assert!(expect[0].abs() < 0.5 && (expect[2] + 10.0).abs() < 1e-4);
    }

    #[test]
    fn a_head_loss_matches_a_hand_value() {
        let d = Device::flex();
        // Two samples, one output: μ = (1, 0), y = (0, 2), raw lv = (0, −1), bounds [−10, 0.5].
        let (min, max) = (t2(&[-10.0], 1, 1, &d), t2(&[0.5], 1, 1, &d));
        let v = vals(head_loss(
            t2(&[1.0, 0.0], 2, 1, &d),
            t2(&[0.0, -1.0], 2, 1, &d),
            t2(&[0.0, 2.0], 2, 1, &d),
            min,
            max,
        ))[0];
        let clamp = |x: f64| -10.0 + softplus(0.5 - softplus(0.5 - x) + 10.0);
        let (l0, l1) = (clamp(0.0), clamp(-1.0));
        let expect = ((1.0 * (-l0).exp() + l0) + (4.0 * (-l1).exp() + l1)) / 2.0 + 0.01 * (0.5 + 10.0);
        assert!((v - expect).abs() < 1e-12, "{v} vs {expect}");
    }

    #[test]
    fn cross_entropy_matches_a_hand_value() {
        let d = Device::flex();
        let logits = t2(&[1.0, 2.0, 0.0, 5.0, 5.0, 5.0], 2, 3, &d);
        let v = vals(cross_entropy(logits, &[1, 0]))[0];
        let row0 = (1.0f64.exp() + 2.0f64.exp() + 1.0).ln() - 2.0;
        let row1 = 3.0f64.ln();
        assert!((v - (row0 + row1) / 2.0).abs() < 1e-12, "{v}");
    }

    #[test]
    #[should_panic(expected = "need more than 3 classes")]
    fn cross_entropy_refuses_a_label_beyond_its_classes() {
        let logits = t2(&[0.0; 3], 1, 3, &Device::flex());
        let _ = cross_entropy(logits, &[3]);
    }

    /// The decoder's and classifier's losses against central finite differences, in f64.
    #[test]
    fn gradients_match_finite_differences() {
        let ad = Device::flex().autodiff();
        let x0 = [0.3, -0.7, 1.1, 0.2, -0.4, 0.9];
        type Loss = fn(Tensor<2>) -> Tensor<1>;
        let cases: [(&str, Loss); 3] = [
            ("head_loss on the mean", |x| {
                let d = x.device();
                let (min, max) = (t2(&[-10.0, -2.0], 1, 2, &d), t2(&[0.5, 0.5], 1, 2, &d));
                head_loss(
                    x,
                    t2(&[0.1, -3.0, 0.4, 0.0, 1.0, -0.5], 3, 2, &d),
                    t2(&[0.0; 6], 3, 2, &d),
                    min,
                    max,
                )
            }),
            ("head_loss on the log-variance", |x| {
                let d = x.device();
                let (min, max) = (t2(&[-10.0, -2.0], 1, 2, &d), t2(&[0.5, 0.5], 1, 2, &d));
                head_loss(
                    t2(&[1.0, 0.5, -0.5, 0.0, 2.0, 0.1], 3, 2, &d),
                    x,
                    t2(&[0.0; 6], 3, 2, &d),
                    min,
                    max,
                )
            }),
            ("cross_entropy", |x| cross_entropy(x, &[1, 0, 1])),
        ];
        for (name, loss) in cases {
            let x = t2(&x0, 3, 2, &ad).require_grad();
            let grads = loss(x.clone()).backward();
            let g = vals(x.grad(&grads).unwrap());
            let h = 1e-6;
            for k in 0..x0.len() {
                let at = |delta: f64| {
                    let mut p = x0.to_vec();
                    p[k] += delta;
                    vals(loss(t2(&p, 3, 2, &Device::flex())))[0]
                };
                let fd = (at(h) - at(-h)) / (2.0 * h);
                assert!((g[k] - fd).abs() < 1e-6 * (1.0 + fd.abs()), "{name} ∂/∂x{k}: {} vs {fd}", g[k]);
            }
        }
    }
}
