//! The tanh-squashed diagonal Gaussian policy head (docs/dataset.md §2.2 for SAC's
//! `DiagGaussianActor` + `SquashedNormal`, docs/backbone.md §3.2 for CSRO's `TanhGaussianPolicy`).

use std::f64::consts::{LN_2, PI};

use burn::tensor::Tensor;
use omrl_kernels::math;
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::ops;
use super::tensor::{host, normal};

/// How the raw log-σ half of a policy network's output is mapped into its allowed range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum LogStdBound {
    /// pytorch_sac (docs/dataset.md §2.2): `log σ = lo + ½·(hi − lo)·(tanh(raw) + 1)`, smooth, SAC uses [−5, 2].
    TanhAffine {
        /// Lower end of the range.
        lo: f64,
        /// Upper end of the range.
        hi: f64,
    },
    /// rlkit / CSRO (docs/backbone.md §3.2): `log σ = clamp(raw, lo, hi)`, CSRO uses [−20, 0].
    Clamp {
        /// Lower end of the range.
        lo: f64,
        /// Upper end of the range.
        hi: f64,
    },
}

impl LogStdBound {
    /// pytorch_sac's `log_std_bounds: [-5, 2]` (docs/dataset.md §2.2).
    pub const SAC: Self = Self::TanhAffine { lo: -5.0, hi: 2.0 };
    /// CSRO's `LOG_SIG_MIN = -20`, `LOG_SIG_MAX = 0` (docs/backbone.md §3.2, docs/paper-vs-code.md §6.32).
    pub const CSRO: Self = Self::Clamp { lo: -20.0, hi: 0.0 };

    fn apply(self, raw: Tensor<2>) -> Tensor<2> {
        match self {
            Self::TanhAffine { lo, hi } => {
                ops::tanh(raw).add_scalar(1.0).mul_scalar(0.5 * (hi - lo)).add_scalar(lo)
            }
            Self::Clamp { lo, hi } => raw.clamp(lo, hi),
        }
    }
}

/// A batch of tanh-squashed diagonal Gaussians: `a = tanh(u)`, `u ~ N(μ, σ²)` per dimension.
#[derive(Debug, Clone)]
pub struct TanhGaussian {
    /// Pre-squash mean `μ`, `[B, A]`.
    pub mean: Tensor<2>,
    /// Bounded `log σ`, `[B, A]`.
    pub log_std: Tensor<2>,
}

/// A reparameterised sample with its log-density.
#[derive(Debug, Clone)]
pub struct TanhSample {
    /// The squashed action `tanh(u)`, `[B, A]`.
    pub action: Tensor<2>,
    /// `log π(a)` summed over action dimensions, `[B, 1]`.
    pub log_prob: Tensor<2>,
}

impl TanhGaussian {
    /// Splits a network output `[B, 2A]` into `μ` (first A columns) and raw `log σ` (last A),
    /// as pytorch_sac's `chunk(2, dim=-1)` does, and bounds `log σ`.
    pub fn from_output(output: Tensor<2>, bound: LogStdBound) -> Self {
        let [_, width] = output.dims();
        assert!(width % 2 == 0, "a Gaussian head needs an even output width, got {width}");
        let a = width / 2;
        let log_std = bound.apply(output.clone().narrow(1, a, a));
        Self { mean: output.narrow(1, 0, a), log_std }
    }

    /// The deterministic action `tanh(μ)` (the evaluation action, docs/dataset.md §2.3 and docs/backbone.md §3.2).
    pub fn deterministic(&self) -> Tensor<2> {
        ops::tanh(self.mean.clone())
    }

    /// Reparameterised sample `u = μ + σ·ε` with caller-supplied standard-normal noise `eps`
    /// (`[B, A]`, drawn from an explicit stream), `a = tanh(u)`, and
    /// `log π(a) = Σ [log N(u; μ, σ) − log|d tanh(u)/du|]`, the correction computed stably as
    /// [`tanh_log_det_jacobian`] (pytorch_sac's `SquashedNormal`). Since `(u − μ)/σ = ε`,
    /// `log N(u; μ, σ) = −ε²/2 − log σ − ½ log 2π`, which has the same gradients as PyTorch's
    /// `Normal.log_prob(rsample())`.
    pub fn rsample(&self, eps: Tensor<2>) -> TanhSample {
        self.rsample_with(eps, TanhCorrection::Exact)
    }

    /// Actions on the host, row-major `[B, A]`: `tanh(μ)` if `deterministic`, else
    /// `tanh(μ + σ·ε)` with ε drawn row by row from `rng`, clamped to `[−1, 1]` (pytorch_sac's
    /// `act`, rlkit's `get_action`).
    pub fn host_actions(&self, deterministic: bool, rng: &mut (impl Rng + ?Sized)) -> Vec<f64> {
        let mean = host(self.mean.clone());
        let std = host(ops::exp(self.log_std.clone()));
        mean.iter()
            .zip(&std)
            .map(|(&m, &s)| {
                let u = if deterministic { f64::from(m) } else { f64::from(m) + f64::from(s) * normal(rng) };
                math::tanh(u).clamp(-1.0, 1.0)
            })
            .collect()
    }

    /// [`TanhGaussian::rsample`] with the tanh correction term chosen by `correction`.
    pub fn rsample_with(&self, eps: Tensor<2>, correction: TanhCorrection) -> TanhSample {
        let u = self.mean.clone().add(ops::exp(self.log_std.clone()).mul(eps.clone()));
        let gauss =
            eps.square().mul_scalar(-0.5).sub(self.log_std.clone()).sub_scalar(0.5 * math::ln(2.0 * PI));
        let action = ops::tanh(u.clone());
        let log_det = match correction {
            TanhCorrection::Exact => tanh_log_det_jacobian(u),
            TanhCorrection::Epsilon(e) => ops::log(action.clone().square().neg().add_scalar(1.0 + e)),
        };
        TanhSample { action, log_prob: gauss.sub(log_det).sum_dim(1) }
    }
}

/// How [`TanhGaussian::rsample_with`] computes the `log|d tanh(u)/du|` term of `log π`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TanhCorrection {
    /// The exact, finite-everywhere form (pytorch_sac's `TanhTransform`, docs/dataset.md §2.2).
    Exact,
    /// rlkit's `TanhNormal.log_prob`: `log(1 − tanh²(u) + ε)` with ε = 1e-6 in CSRO (docs/backbone.md §3.2).
    Epsilon(f64),
}

impl TanhCorrection {
    /// CSRO's rlkit policy (docs/backbone.md §3.2).
    pub const RLKIT: Self = Self::Epsilon(1e-6);
}

/// `log(1 − tanh²(u)) = 2·(log 2 − u − softplus(−2u))`, the tanh change-of-variables term as
/// PyTorch's `TanhTransform.log_abs_det_jacobian` computes it (finite for any `u`).
pub fn tanh_log_det_jacobian<const D: usize>(u: Tensor<D>) -> Tensor<D> {
    ops::softplus(u.clone().mul_scalar(-2.0)).add(u).neg().add_scalar(LN_2).mul_scalar(2.0)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    fn t2(v: Vec<f32>, rows: usize, cols: usize) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v, [rows, cols]), &Device::flex())
    }

    fn vals(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_into_vec::<f32>().unwrap()
    }

    #[test]
    fn log_std_bounds() {
        let raw = t2(vec![-100.0, 0.0, 100.0], 1, 3);
        let sac = vals(LogStdBound::SAC.apply(raw.clone()));
        assert!((sac[0] + 5.0).abs() < 1e-5 && (sac[1] + 1.5).abs() < 1e-6 && (sac[2] - 2.0).abs() < 1e-5);
        assert_eq!(vals(LogStdBound::CSRO.apply(raw)), vec![-20.0, 0.0, 0.0]);
    }

    #[test]
    fn jacobian_matches_the_naive_formula_and_stays_finite() {
        let u = [-30.0f32, -3.0, -0.5, 0.0, 0.7, 4.0, 30.0];
        let got = vals(tanh_log_det_jacobian(t2(u.to_vec(), 1, u.len())));
        for (&x, g) in u.iter().zip(got) {
            assert!(g.is_finite());
            let naive = (1.0 - f64::from(x).tanh().powi(2)).ln();
            if naive.is_finite() && x.abs() < 5.0 {
                assert!((f64::from(g) - naive).abs() < 1e-5, "u = {x}: {g} vs {naive}");
            }
        }
    }

    /// The density of `a = tanh(u)` by the change of variables, checked against an independent
    /// computation: the Gaussian density of `u = atanh(a)` divided by a central finite difference
    /// of `tanh` at `u`.
    #[test]
    fn log_prob_is_the_change_of_variables_density() {
        let (mu, log_std) = (vec![0.3f32, -1.2, 0.8], vec![-0.4f32, 0.5, -1.5]);
        let eps = vec![0.9f32, -1.7, 0.2];
        // Columns [μ | raw log σ] with a clamp wide enough to be the identity.
        let dist = TanhGaussian::from_output(
            t2(vec![mu[0], mu[1], mu[2], log_std[0], log_std[1], log_std[2]], 1, 6),
            LogStdBound::Clamp { lo: -10.0, hi: 10.0 },
        );
        let s = dist.rsample(t2(eps.clone(), 1, 3));
        let action = vals(s.action);
        let mut expect = 0.0f64;
        for i in 0..3 {
            let (m, ls, e) = (f64::from(mu[i]), f64::from(log_std[i]), f64::from(eps[i]));
            let u = m + ls.exp() * e;
            assert!((f64::from(action[i]) - u.tanh()).abs() < 1e-6);
            let gauss = -((u - m) / ls.exp()).powi(2) / 2.0 - ls - 0.5 * (2.0 * PI).ln();
            let h = 1e-5;
            let dtanh = ((u + h).tanh() - (u - h).tanh()) / (2.0 * h);
            expect += gauss - dtanh.ln();
        }
        let got = f64::from(vals(s.log_prob)[0]);
        assert!((got - expect).abs() < 1e-4, "{got} vs {expect}");
        for (d, m) in vals(dist.deterministic()).iter().zip(&mu) {
            assert!((d - m.tanh()).abs() < 1e-6);
        }
    }

    #[test]
    fn rlkit_correction_adds_epsilon_inside_the_log() {
        let dist = TanhGaussian::from_output(t2(vec![0.2, 3.0, -0.5, 0.0], 1, 4), LogStdBound::CSRO);
        let eps = t2(vec![0.4, 2.0], 1, 2);
        let exact = vals(dist.rsample(eps.clone()).log_prob)[0];
        let rlkit = dist.rsample_with(eps, TanhCorrection::RLKIT);
        let a = vals(rlkit.action);
        // Same Gaussian part; only the correction term differs, by log(1 − a² + 1e-6) vs log(1 − a²).
        let shift: f64 = a
            .iter()
            .map(|&x| (1.0 - f64::from(x).powi(2)).ln() - (1.0 - f64::from(x).powi(2) + 1e-6).ln())
            .sum();
        let got = f64::from(vals(rlkit.log_prob)[0]) - f64::from(exact);
        assert!((got - shift).abs() < 1e-3, "{got} vs {shift}");
        assert!(shift < -1e-3, "the saturated dimension must feel ε: {shift}");
    }
}
