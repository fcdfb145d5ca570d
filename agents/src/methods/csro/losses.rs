//! CSRO's encoder losses (docs/backbone.md §3.3 steps 7, 9, 10): q_ψ's NLL, the minMI (CLUB)
//! term in O(T·N·L), and the FOCAL distance-metric term (DML).

use burn::tensor::{Tensor, TensorData};

use super::config::{ClubVariance, DmlAveraging};
use crate::nn::ops::{self, softplus};

/// q_ψ's Gaussian `(mean, variance)`, each `[T·N, L]`, from its raw `[T·N, 2L]` output
/// (docs/backbone.md §3.3 step 7, docs/paper-vs-code.md §6.7).
pub fn club_moments(raw: Tensor<2>, variance: ClubVariance) -> (Tensor<2>, Tensor<2>) {
    let [_, width] = raw.dims();
    let l = width / 2;
    match variance {
        ClubVariance::Reference => {
            let out = ops::tanh(raw);
            (out.clone().narrow(1, 0, l), softplus(out.narrow(1, l, l)))
        }
        ClubVariance::Standard => (raw.clone().narrow(1, 0, l), ops::exp(ops::tanh(raw.narrow(1, l, l)))),
    }
}

/// q_ψ's loss `mean_{t,n,l}[(e − m)²/(2v) + ½·log v]`, the Gaussian NLL of the (detached)
/// embeddings without its constant (docs/backbone.md §3.3 step 7; the caller applies `club_model_loss_weight`).
pub fn club_nll(embeddings: Tensor<2>, mean: Tensor<2>, var: Tensor<2>) -> Tensor<1> {
    let fit = embeddings.sub(mean).square().div(var.clone().mul_scalar(2.0));
    fit.add(ops::log(var).mul_scalar(0.5)).mean()
}

/// The minMI term `positive − negative` of docs/backbone.md §3.3 step 9 (the caller applies λ), for
/// `tasks` tasks of `N` rows each (`[T·N, L]`, task-major):
/// - `positive = −mean_{t,i,l} (e_ti − m_ti)² / v_ti`,
/// - `negative = −mean_{t,i,j,l} (e_tj − m_ti)² / v_ti` over all N² ordered pairs of a task.
///
/// The negative term uses `mean_j (e_tj − m)² = mean_j e_tj² − 2m·mean_j e_tj + m²`, so it costs
/// O(T·N·L) instead of the reference's (T, N², L) tensor (docs/paper-vs-code.md §6.31); [`min_mi_naive`] is the
/// literal formula it is tested against.
pub fn min_mi(embeddings: Tensor<2>, mean: Tensor<2>, var: Tensor<2>, tasks: usize) -> Tensor<1> {
    let [rows, l] = embeddings.dims();
    let n = rows / tasks;
    let e = embeddings.reshape([tasks, n, l]);
    let (m, v) = (mean.reshape([tasks, n, l]), var.reshape([tasks, n, l]));
    let positive = e.clone().sub(m.clone()).square().div(v.clone()).mean().neg();
    let e_mean = e.clone().mean_dim(1);
    let e_sq_mean = e.square().mean_dim(1);
    let pair_mean = e_sq_mean.sub(m.clone().mul(e_mean).mul_scalar(2.0)).add(m.square());
    let negative = pair_mean.div(v).mean().neg();
    positive.sub(negative)
}

/// [`min_mi`] by the reference's literal O(T·N²·L) construction, for tests and benchmarks.
pub fn min_mi_naive(embeddings: Tensor<2>, mean: Tensor<2>, var: Tensor<2>, tasks: usize) -> Tensor<1> {
    let [rows, l] = embeddings.dims();
    let n = rows / tasks;
    let e = embeddings.reshape([tasks, n, l]);
    let (m, v) = (mean.reshape([tasks, n, l]), var.reshape([tasks, n, l]));
    let positive = e.clone().sub(m.clone()).square().div(v.clone()).mean().neg();
    // [T, i, j, L]: e_tj against m_ti.
    let e_j = e.unsqueeze_dim::<4>(1).expand([tasks, n, n, l]);
    let m_i = m.unsqueeze_dim::<4>(2).expand([tasks, n, n, l]);
    let v_i = v.unsqueeze_dim::<4>(2).expand([tasks, n, n, l]);
    let negative = e_j.sub(m_i).square().div(v_i).reshape([tasks * n * n, l]).mean_dim(0).mean().neg();
    positive.sub(negative)
}

/// FOCAL's distance-metric loss on the per-task means `z` (`[T, L]`) of a meta-batch whose
/// tasks are `task_ids` (docs/backbone.md §3.3 step 10, docs/paper-vs-code.md §6.9): over unordered pairs t < u with
/// `d = mean_l (z_t − z_u)²`, same-task pairs add `sqrt(d + 1e-3)` and different-task pairs add
/// `1/(d + 0.1)`; the sums are averaged as `averaging` says.
pub fn dml(z: Tensor<2>, task_ids: &[usize], averaging: DmlAveraging) -> Tensor<1> {
    let [t, l] = z.dims();
    assert_eq!(t, task_ids.len(), "one task id per row of z");
    let device = z.device();
    let d = z.clone().unsqueeze_dim::<3>(1).sub(z.unsqueeze_dim::<3>(0)).square().sum_dim(2).reshape([t, t]);
    let d = d.div_scalar(l as f64);
    let mut same = vec![0.0f32; t * t];
    let mut diff = vec![0.0f32; t * t];
    for i in 0..t {
        for j in i + 1..t {
            let cell = if task_ids[i] == task_ids[j] { &mut same } else { &mut diff };
            cell[i * t + j] = 1.0;
        }
    }
    let n_pos = same.iter().sum::<f32>() as f64;
    let n_neg = diff.iter().sum::<f32>() as f64;
    let dtype = d.dtype();
    let mask = |m: Vec<f32>| Tensor::<2>::from_data(TensorData::new(m, [t, t]), (&device, dtype));
    let pos = ops::sqrt(d.clone().add_scalar(1e-3)).mul(mask(same)).sum();
    let neg = d.add_scalar(0.1).recip().mul(mask(diff)).sum();
    match averaging {
        DmlAveraging::Separate => pos.div_scalar(n_pos + 1e-3).add(neg.div_scalar(n_neg + 1e-3)),
        DmlAveraging::Joint => pos.add(neg).div_scalar((n_pos + n_neg).max(1.0)),
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance
mod tests {
    use super::*;
    use burn::tensor::{DType, Device};
    use rand::Rng;

    fn dev() -> Device {
        Device::flex()
    }

    fn t2(v: &[f64], rows: usize, cols: usize, device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [rows, cols]), (device, DType::F64))
    }

    fn scalar(x: Tensor<1>) -> f64 {
        x.into_data().convert::<f64>().try_to_vec::<f64>().unwrap()[0]
    }

    fn random(n: usize, lo: f64, hi: f64, seed: u64) -> Vec<f64> {
        let mut rng = omrl_sim::seeding::stream(seed, &["losses-test"]);
        (0..n).map(|_| rng.random_range(lo..hi)).collect()
    }

    #[test]
    fn club_moments_follow_each_family() {
        let raw = t2(&[0.5, -3.0], 1, 2, &dev());
        let (m, v) = club_moments(raw.clone(), ClubVariance::Reference);
        let (m, v) = (scalar(m.reshape([1])), scalar(v.reshape([1])));
        assert!((m - 0.5f64.tanh()).abs() < 1e-9);
        assert!((v - (1.0 + (-3.0f64).tanh().exp()).ln()).abs() < 1e-9);
        let (m, v) = club_moments(raw, ClubVariance::Standard);
        assert!((scalar(m.reshape([1])) - 0.5).abs() < 1e-12);
        assert!((scalar(v.reshape([1])) - (-3.0f64).tanh().exp()).abs() < 1e-9);
    }

    #[test]
    fn club_nll_matches_a_hand_value() {
        let e = t2(&[1.0, 0.0], 1, 2, &dev());
        let m = t2(&[0.5, 0.5], 1, 2, &dev());
        let v = t2(&[0.5, 2.0], 1, 2, &dev());
        // ((0.25/1) + ½ln 0.5 + (0.25/4) + ½ln 2) / 2
        let expect = (0.25 + 0.0625) / 2.0;
        assert!((scalar(club_nll(e, m, v)) - expect).abs() < 1e-12);
    }

    #[test]
    fn min_mi_matches_a_hand_value() {
        // One task, two rows, L = 1, v = 1: e = [0, 2], m = [0, 1].
        let (e, m, v) =
            (t2(&[0.0, 2.0], 2, 1, &dev()), t2(&[0.0, 1.0], 2, 1, &dev()), t2(&[1.0, 1.0], 2, 1, &dev()));
        // positive = −(0 + 1)/2; negative = −((0−0)² + (2−0)² + (0−1)² + (2−1)²)/4 = −6/4.
        assert!((scalar(min_mi(e, m, v, 1)) - (-0.5 + 1.5)).abs() < 1e-12);
    }

    #[test]
    fn min_mi_equals_the_naive_formula_on_random_inputs() {
        for (seed, (t, n, l)) in [(3, 5, 4), (5, 17, 3), (1, 1, 2)].into_iter().enumerate() {
            let rows = t * n;
            let e = random(rows * l, -1.0, 1.0, seed as u64);
            let m = random(rows * l, -1.0, 1.0, 10 + seed as u64);
            let v = random(rows * l, 0.31, 1.32, 20 + seed as u64);
            let args = || (t2(&e, rows, l, &dev()), t2(&m, rows, l, &dev()), t2(&v, rows, l, &dev()));
            let (a, b, c) = args();
            let fast = scalar(min_mi(a, b, c, t));
            let (a, b, c) = args();
            let naive = scalar(min_mi_naive(a, b, c, t));
            assert!(
                (fast - naive).abs() < 1e-12 * (1.0 + naive.abs()),
                "T={t} N={n} L={l}: {fast} vs {naive}"
            );
        }
    }

    #[test]
    fn dml_matches_a_hand_value_under_both_averagings() {
        // z rows 0 and 1 of task 7, row 2 of task 9; L = 2.
        let z = t2(&[0.0, 0.0, 0.2, 0.0, 1.0, 1.0], 3, 2, &dev());
        let d01 = 0.02f64;
        let (d02, d12) = (1.0f64, (0.64 + 1.0) / 2.0);
        let pos = (d01 + 1e-3).sqrt();
        let neg = 1.0 / (d02 + 0.1) + 1.0 / (d12 + 0.1);
        let sep = scalar(dml(z.clone(), &[7, 7, 9], DmlAveraging::Separate));
        assert!((sep - (pos / (1.0 + 1e-3) + neg / (2.0 + 1e-3))).abs() < 1e-9, "{sep}");
        let joint = scalar(dml(z, &[7, 7, 9], DmlAveraging::Joint));
        assert!((joint - (pos + neg) / 3.0).abs() < 1e-9, "{joint}");
    }

    /// Gradients of the custom losses against central finite differences, in f64.
    #[test]
    fn gradients_match_finite_differences() {
        let ad = Device::flex().autodiff();
        let (t, n, l) = (2, 3, 2);
        let rows = t * n;
        let e = random(rows * l, -1.0, 1.0, 40);
        let m = random(rows * l, -1.0, 1.0, 41);
        let v = random(rows * l, 0.4, 1.3, 42);
        type Loss = fn(Tensor<2>, &[f64], &[f64]) -> Tensor<1>;
        let cases: [(&str, Loss); 3] = [
            ("min_mi", |x, m, v| {
                let d = x.device();
                min_mi(x, t2(m, 6, 2, &d), t2(v, 6, 2, &d), 2)
            }),
            ("club_nll", |x, m, v| {
                let d = x.device();
                club_nll(x, t2(m, 6, 2, &d), t2(v, 6, 2, &d))
            }),
            ("dml", |x, _, _| dml(x.reshape([3, 4]), &[0, 0, 1], DmlAveraging::Separate)),
        ];
        for (name, loss) in cases {
            let x = t2(&e, rows, l, &ad).require_grad();
            let grads = loss(x.clone(), &m, &v).backward();
            let g = x.grad(&grads).unwrap().into_data().convert::<f64>().try_to_vec::<f64>().unwrap();
            let h = 1e-6;
            for k in 0..e.len() {
                let at = |delta: f64| {
                    let mut p = e.clone();
                    p[k] += delta;
                    scalar(loss(t2(&p, rows, l, &dev()), &m, &v))
                };
                let fd = (at(h) - at(-h)) / (2.0 * h);
                assert!((g[k] - fd).abs() < 1e-6 * (1.0 + fd.abs()), "{name} ∂/∂x{k}: {} vs {fd}", g[k]);
            }
        }
    }
}
