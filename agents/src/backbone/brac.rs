//! BRAC's KL dual estimate, the dual critic's penalty and α (docs/backbone.md §3.3 steps 4, 5,
//! 14, 15; `rlkit/torch/brac/divergences.py`, `brac/utils.py`; docs/paper-vs-code.md §6.11–6.13).

use burn::tensor::Tensor;

use crate::nn::ops::{self, softplus};

/// The per-sample KL dual estimate `D̂ = −softplus(c(s, a_b)) + log(softplus(c(s, a_p)) + 1e-8) + 1`
/// from the dual critic's logits on behaviour actions `a_b` and policy actions `a_p`
/// (docs/backbone.md §3.3 step 4, class `KL`).
pub fn kl_dual_estimate(logit_behaviour: Tensor<2>, logit_policy: Tensor<2>) -> Tensor<2> {
    softplus(logit_behaviour).neg().add(ops::log(softplus(logit_policy).add_scalar(1e-8))).add_scalar(1.0)
}

/// The reference's "gradient penalty", which penalises the dual critic's *value* at the
/// interpolated actions: `weight · mean(max(sqrt(1e-8 + c²) − 1, 0)²)` (docs/backbone.md §3.3 step 4, docs/paper-vs-code.md §6.11).
pub fn output_penalty(logit_interpolated: Tensor<2>, weight: f64) -> Tensor<1> {
    let slope = ops::sqrt(logit_interpolated.square().add_scalar(1e-8));
    slope.sub_scalar(1.0).clamp_min(0.0).square().mean().mul_scalar(weight)
}

/// α as read by the losses: the raw SGD variable clipped to `[0, alpha_max]` (`get_alpha`,
/// `clip_v2`; the raw value itself is never clipped, docs/paper-vs-code.md §6.13).
pub fn read_alpha(raw: f64, alpha_max: f64) -> f64 {
    raw.clamp(0.0, alpha_max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};
    use omrl_kernels::math;

    fn t(v: &[f32]) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len(), 1]), &Device::flex())
    }

    fn vals<const D: usize>(x: Tensor<D>) -> Vec<f32> {
        x.into_data().try_into_vec::<f32>().unwrap()
    }

    fn sp(x: f64) -> f64 {
        math::ln(1.0 + math::exp(x))
    }

    #[test]
    fn softplus_is_exact_and_finite() {
        let got = vals(softplus(t(&[-50.0, -1.0, 0.0, 2.0, 100.0])));
        for (g, x) in got.iter().zip([-50.0f64, -1.0, 0.0, 2.0, 100.0]) {
            let expect = if x > 30.0 { x } else { sp(x) };
            assert!((f64::from(*g) - expect).abs() < 1e-5 * (1.0 + expect.abs()), "{x}: {g}");
        }
    }

    #[test]
    fn dual_estimate_and_penalty_match_hand_values() {
        let d = vals(kl_dual_estimate(t(&[0.5, -2.0]), t(&[1.0, 3.0])));
        for (g, (b, p)) in d.iter().zip([(0.5, 1.0), (-2.0, 3.0)]) {
            let expect = -sp(b) + math::ln(sp(p) + 1e-8) + 1.0;
            assert!((f64::from(*g) - expect).abs() < 1e-5, "{g} vs {expect}");
        }
        // |c| ≤ 1 costs nothing; 3 → (3 − 1)² = 4, −2 → 1; mean over 4 rows × 5.
        let p = vals(output_penalty(t(&[0.3, -1.0, 3.0, -2.0]), 5.0))[0];
        assert!((f64::from(p) - 5.0 * 5.0 / 4.0).abs() < 1e-4, "{p}");
        assert_eq!((read_alpha(-3.0, 10.0), read_alpha(20.0, 10.0), read_alpha(4.0, 10.0)), (0.0, 10.0, 4.0));
    }
}
