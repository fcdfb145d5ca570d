//! The backbone's actor-critic losses (docs/backbone.md §3.3 steps 11, 13, 14), as pure tensor
//! functions so each can be checked against hand-computed values.

use burn::tensor::Tensor;

/// Step 11's target `y = ρ·r + (1 − d)·γ·V̄(s', z)` from rewards, terminal flags and the target
/// V, all `[R, 1]`.
pub fn q_target(
    rewards: Tensor<2>,
    terminals: Tensor<2>,
    v_next: Tensor<2>,
    reward_scale: f64,
    discount: f64,
) -> Tensor<2> {
    let not_done = terminals.neg().add_scalar(1.0);
    rewards.mul_scalar(reward_scale).add(not_done.mul(v_next).mul_scalar(discount))
}

/// Step 11's `L_Q = mean(Q1 − y)² + mean(Q2 − y)²`.
pub fn twin_q_loss(q1: Tensor<2>, q2: Tensor<2>, y: Tensor<2>) -> Tensor<1> {
    q1.sub(y.clone()).square().mean().add(q2.sub(y).square().mean())
}

/// Step 13's `L_V = mean(V − sg(Q_new − log π))²` (without the entropy term when `max_entropy`
/// is off).
pub fn v_loss(v: Tensor<2>, q_new: Tensor<2>, log_pi: Tensor<2>, max_entropy: bool) -> Tensor<1> {
    let target = if max_entropy { q_new.sub(log_pi) } else { q_new };
    v.sub(target.detach()).square().mean()
}

/// Step 14's policy loss `mean[log π − Q_new + α·D̂] + w_μ·mean(μ²) + w_σ·mean(log σ²)`, with the
/// `α·D̂` term only when a divergence is given (BRAC) and `log π` only when `max_entropy`.
#[allow(clippy::too_many_arguments)]
pub fn policy_loss(
    log_pi: Tensor<2>,
    q_new: Tensor<2>,
    divergence: Option<(Tensor<2>, f64)>,
    max_entropy: bool,
    mean: Tensor<2>,
    log_std: Tensor<2>,
    mean_reg_weight: f64,
    std_reg_weight: f64,
) -> Tensor<1> {
    let mut actor = if max_entropy { log_pi.sub(q_new) } else { q_new.neg() };
    if let Some((d, alpha)) = divergence {
        actor = actor.add(d.mul_scalar(alpha));
    }
    let reg = mean
        .square()
        .mean()
        .mul_scalar(mean_reg_weight)
        .add(log_std.square().mean().mul_scalar(std_reg_weight));
    actor.mean().add(reg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{DType, Device, TensorData};

    fn col(v: &[f64]) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len(), 1]), (&Device::flex(), DType::F64))
    }

    fn value(t: Tensor<1>) -> f64 {
        t.into_data().convert::<f64>().try_into_vec::<f64>().unwrap()[0]
    }

    #[test]
    fn q_target_and_loss_match_hand_values() {
        // ρ = 100, γ = 0.9: y = [100·(−0.5) + 0.9·(−10), 100·(−0.2) + 0] (second row terminal).
        let y = q_target(col(&[-0.5, -0.2]), col(&[0.0, 1.0]), col(&[-10.0, -7.0]), 100.0, 0.9);
        let yv = y.clone().into_data().convert::<f64>().try_into_vec::<f64>().unwrap();
        assert!((yv[0] + 59.0).abs() < 1e-12 && (yv[1] + 20.0).abs() < 1e-12, "{yv:?}");
        let l = value(twin_q_loss(col(&[-58.0, -21.0]), col(&[-60.0, -20.0]), y));
        assert!((l - ((1.0 + 1.0) / 2.0 + (1.0 + 0.0) / 2.0)).abs() < 1e-12, "{l}");
    }

    #[test]
    fn v_and_policy_losses_match_hand_values() {
        let (q_new, log_pi) = (col(&[-3.0, -1.0]), col(&[0.5, -0.5]));
        // V target = Q_new − log π = [−3.5, −0.5].
        let v = value(v_loss(col(&[-3.0, 0.0]), q_new.clone(), log_pi.clone(), true));
        assert!((v - (0.25 + 0.25) / 2.0).abs() < 1e-12);
        let v = value(v_loss(col(&[-3.0, 0.0]), q_new.clone(), log_pi.clone(), false));
        assert!((v - (0.0 + 1.0) / 2.0).abs() < 1e-12);
        let (mu, ls) = (col(&[1.0, -2.0]), col(&[-1.0, 0.0]));
        // mean(log π − Q) = (3.5 + 0.5)/2 = 2; reg = 1e-3·2.5 + 1e-3·0.5.
        let p =
            value(policy_loss(log_pi.clone(), q_new.clone(), None, true, mu.clone(), ls.clone(), 1e-3, 1e-3));
        assert!((p - (2.0 + 1e-3 * 2.5 + 1e-3 * 0.5)).abs() < 1e-12, "{p}");
        // BRAC adds α·mean(D̂) = 10·(0.1 + 0.3)/2.
        let d = Some((col(&[0.1, 0.3]), 10.0));
        let p = value(policy_loss(log_pi, q_new, d, true, mu, ls, 0.0, 0.0));
        assert!((p - (2.0 + 2.0)).abs() < 1e-12, "{p}");
    }
}
