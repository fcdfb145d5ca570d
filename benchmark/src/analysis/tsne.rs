//! Exact t-SNE (van der Maaten & Hinton, JMLR 2008), for the paper's Figure 8: at most a
//! thousand points (10 test tasks × 100 contexts), so the O(n²) form needs no approximation.
//!
//! The optimisation is the common one (the original paper's and scikit-learn's exact method):
//! per-point Gaussian bandwidths by bisection to the target perplexity (clamped to (n − 1) / 3
//! for small n), symmetrised affinities p_ij = (p_j|i + p_i|j) / 2n, a Student-t (one degree of
//! freedom) kernel in 2-D, gradient descent with momentum 0.5 then 0.8, early exaggeration 12
//! over the first quarter of the iterations (at most 250), per-coordinate gains (+0.2 / ×0.8,
//! at least 0.01) and the learning rate max(n / 48, 50). The start is N(0, 10⁻⁴ I) from the
//! caller's RNG; every sum runs in a fixed order, so the result is a function of the points and
//! the RNG alone, for any thread count.

use omrl_kernels::math;
use omrl_kernels::normal::standard_normal;
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The t-SNE settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TsneConfig {
    /// Target perplexity (the effective number of neighbours; 30 is the usual default).
    pub perplexity: f64,
    /// Gradient-descent iterations.
    pub iterations: usize,
}

impl Default for TsneConfig {
    /// Perplexity 30 and 1000 iterations.
    fn default() -> Self {
        Self { perplexity: 30.0, iterations: 1000 }
    }
}

/// The embedding of [`tsne`].
#[derive(Debug, Clone, PartialEq)]
pub struct Embedding {
    /// One 2-D point per input point, in input order.
    pub points: Vec<[f64; 2]>,
    /// KL(P ‖ Q) at the end (without exaggeration).
    pub kl_divergence: f64,
}

/// Early exaggeration factor.
const EXAGGERATION: f64 = 12.0;
/// Floor of the joint affinities, as in the reference implementations.
const P_FLOOR: f64 = 1e-12;

/// Embeds `points` (all equally wide) in 2-D. Errors: fewer than 2 points, points of different
/// widths or with non-finite values, a perplexity below 1, or 0 iterations.
pub fn tsne(points: &[Vec<f64>], cfg: &TsneConfig, mut rng: &mut impl Rng) -> anyhow::Result<Embedding> {
    let n = points.len();
    anyhow::ensure!(n >= 2, "t-SNE needs at least 2 points, got {n}");
    anyhow::ensure!(cfg.perplexity >= 1.0, "t-SNE perplexity must be at least 1, got {}", cfg.perplexity);
    anyhow::ensure!(cfg.iterations >= 1, "t-SNE needs at least 1 iteration");
    let width = points[0].len();
    anyhow::ensure!(
        points.iter().all(|p| p.len() == width && p.iter().all(|v| v.is_finite())),
        "t-SNE points must be equally wide ({width}) and finite"
    );
    let p = joint_affinities(points, cfg.perplexity.min((n - 1) as f64 / 3.0).max(1.0));
    let mut y: Vec<[f64; 2]> =
        (0..n).map(|_| [standard_normal(&mut rng) * 1e-4, standard_normal(&mut rng) * 1e-4]).collect();
    let (mut update, mut gains) = (vec![[0.0f64; 2]; n], vec![[1.0f64; 2]; n]);
    let learning_rate = (n as f64 / EXAGGERATION / 4.0).max(50.0);
    let early = (cfg.iterations / 4).min(250);
    for it in 0..cfg.iterations {
        let (exaggeration, momentum) = if it < early { (EXAGGERATION, 0.5) } else { (1.0, 0.8) };
        let grad = gradient(&p, &y, exaggeration);
        for i in 0..n {
            for d in 0..2 {
                let g = grad[i][d];
                gains[i][d] = if (g > 0.0) != (update[i][d] > 0.0) {
                    gains[i][d] + 0.2
                } else {
                    (gains[i][d] * 0.8).max(0.01)
                };
                update[i][d] = momentum * update[i][d] - learning_rate * gains[i][d] * g;
                y[i][d] += update[i][d];
            }
        }
    }
    let kl_divergence = kl(&p, &y);
    Ok(Embedding { points: y, kl_divergence })
}

/// The symmetrised joint affinities P (row-major n × n, zero diagonal), each row's bandwidth
/// bisected so that the conditional distribution's perplexity is `perplexity`.
fn joint_affinities(points: &[Vec<f64>], perplexity: f64) -> Vec<f64> {
    let n = points.len();
    let target = math::ln(perplexity);
    let rows: Vec<Vec<f64>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let d: Vec<f64> = points
                .iter()
                .map(|q| points[i].iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f64>())
                .collect();
            // Distances relative to the nearest other point: the same P, no underflow.
            let nearest = (0..n).filter(|&j| j != i).map(|j| d[j]).fold(f64::INFINITY, f64::min);
            let conditional = |beta: f64| {
                let w: Vec<f64> =
                    (0..n).map(|j| if j == i { 0.0 } else { math::exp(-(d[j] - nearest) * beta) }).collect();
                let sum: f64 = w.iter().sum();
                let entropy =
                    math::ln(sum) + beta * (0..n).map(|j| (d[j] - nearest) * w[j]).sum::<f64>() / sum;
                (w.into_iter().map(|v| v / sum).collect::<Vec<_>>(), entropy)
            };
            let (mut beta, mut lo, mut hi) = (1.0, 0.0, f64::INFINITY);
            let mut row = conditional(beta);
            for _ in 0..200 {
                if (row.1 - target).abs() < 1e-5 {
                    break;
                }
                // Entropy falls as the precision β grows.
                if row.1 > target {
                    lo = beta;
                    beta = if hi.is_finite() { (beta + hi) / 2.0 } else { beta * 2.0 };
                } else {
                    hi = beta;
                    beta = (beta + lo) / 2.0;
                }
                row = conditional(beta);
            }
            row.0
        })
        .collect();
    let mut p = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            if i != j {
                p[i * n + j] = ((rows[i][j] + rows[j][i]) / (2.0 * n as f64)).max(P_FLOOR);
            }
        }
    }
    p
}

/// ∂KL/∂y_i = 4 Σ_j (e·p_ij − q_ij) w_ij (y_i − y_j), with w_ij = 1 / (1 + ‖y_i − y_j‖²) and
/// q_ij = w_ij / Σ w: per row, A_i = Σ_j p_ij w_ij (y_i − y_j) and B_i = Σ_j w_ij² (y_i − y_j),
/// so the gradient is 4 (e·A_i − B_i / Σ w) once the rows' Σ w are added up in row order.
fn gradient(p: &[f64], y: &[[f64; 2]], exaggeration: f64) -> Vec<[f64; 2]> {
    let n = y.len();
    let rows: Vec<([f64; 2], [f64; 2], f64)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (mut a, mut b, mut z) = ([0.0; 2], [0.0; 2], 0.0);
            for j in 0..n {
                if j == i {
                    continue;
                }
                let (dx, dy) = (y[i][0] - y[j][0], y[i][1] - y[j][1]);
                let w = 1.0 / (1.0 + dx * dx + dy * dy);
                let (pw, ww) = (p[i * n + j] * w, w * w);
                a = [a[0] + pw * dx, a[1] + pw * dy];
                b = [b[0] + ww * dx, b[1] + ww * dy];
                z += w;
            }
            (a, b, z)
        })
        .collect();
    let z: f64 = rows.iter().map(|r| r.2).sum();
    rows.iter().map(|(a, b, _)| [0, 1].map(|d| 4.0 * (exaggeration * a[d] - b[d] / z))).collect()
}

/// KL(P ‖ Q) of the embedding `y`.
fn kl(p: &[f64], y: &[[f64; 2]]) -> f64 {
    let n = y.len();
    let w = |i: usize, j: usize| {
        let (dx, dy) = (y[i][0] - y[j][0], y[i][1] - y[j][1]);
        1.0 / (1.0 + dx * dx + dy * dy)
    };
    let z: f64 =
        (0..n).flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j))).map(|(i, j)| w(i, j)).sum();
    let mut kl = 0.0;
    for i in 0..n {
        for j in (0..n).filter(|&j| j != i) {
            let pij = p[i * n + j];
            kl += pij * math::ln(pij / (w(i, j) / z));
        }
    }
    kl
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance
mod tests {
    use omrl_sim::seeding::stream;

    use super::*;

    /// Two Gaussian clusters of 15 points in 5-D, centred at 0 and at 10 on every axis.
    fn clusters() -> Vec<Vec<f64>> {
        let mut rng = stream(0, &["tsne-test", "points"]);
        (0..30)
            .map(|i| {
                let centre = if i < 15 { 0.0 } else { 10.0 };
                (0..5).map(|_| centre + standard_normal(&mut rng)).collect()
            })
            .collect()
    }

    fn embed(seed: u64) -> Embedding {
        let cfg = TsneConfig { iterations: 300, ..TsneConfig::default() };
        tsne(&clusters(), &cfg, &mut stream(seed, &["tsne-test", "init"])).unwrap()
    }

    #[test]
    fn separated_clusters_stay_separated() {
        let e = embed(1);
        let d = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let (left, right) = e.points.split_at(15);
        let spread = |c: &[[f64; 2]]| {
            let m = [0, 1].map(|k| c.iter().map(|p| p[k]).sum::<f64>() / c.len() as f64);
            (m, c.iter().map(|&p| d(p, m)).fold(0.0, f64::max))
        };
        let ((ml, rl), (mr, rr)) = (spread(left), spread(right));
        assert!(d(ml, mr) > 2.0 * (rl + rr), "centres {ml:?} {mr:?}, radii {rl} {rr}");
        assert!(e.kl_divergence.is_finite() && e.kl_divergence >= 0.0, "{}", e.kl_divergence);
    }

    #[test]
    fn the_embedding_is_a_function_of_the_points_and_the_seed() {
        let a = embed(1);
        let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        assert_eq!(a, one_thread.install(|| embed(1)));
        assert_ne!(a, embed(2));
    }

    #[test]
    fn bad_input_is_an_error() {
        let mut rng = stream(0, &["t"]);
        let cfg = TsneConfig::default();
        let err = |points: &[Vec<f64>], cfg: &TsneConfig| {
            tsne(points, cfg, &mut stream(0, &["t"])).unwrap_err().to_string()
        };
        assert!(err(&[vec![0.0]], &cfg).contains("at least 2 points"));
        assert!(err(&[vec![0.0], vec![0.0, 1.0]], &cfg).contains("equally wide"));
        assert!(err(&[vec![0.0], vec![f64::NAN]], &cfg).contains("finite"));
        assert!(err(&[vec![0.0], vec![1.0]], &TsneConfig { perplexity: 0.5, ..cfg }).contains("perplexity"));
        // Identical points are fine: uniform affinities.
        assert!(tsne(&vec![vec![1.0]; 4], &cfg, &mut rng).unwrap().points.iter().all(|p| p[0].is_finite()));
    }
}
