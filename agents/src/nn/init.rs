//! Weight initialisers drawing from an explicit RNG stream (determinism rule: no burn or global
//! RNG anywhere; every number a network starts from is a function of its stream).
//!
//! All functions return weights in burn's `Linear` layout, `[in_features, out_features]`
//! row-major, so `y = x·W + b`. The reference (PyTorch) stores `[out, in]`; the fan conventions
//! below are stated in PyTorch's terms because that is where they matter.

use burn::module::{Param, ParamId};
use burn::tensor::{Device, Tensor, TensorData};
use omrl_kernels::normal::standard_normal;
use rand::Rng;
use rand_distr::Uniform;

/// A trainable parameter holding `values` (row-major, shape `dims`) whose id is drawn from `rng`.
///
/// burn gives every new parameter a random id from a process-wide generator; the ids are written
/// into checkpoints and key the optimiser's state, so they would make two identical runs write
/// different files. Drawing them from the network's own stream makes every checkpoint byte a
/// function of the seed (docs/determinism.md §Files).
pub fn param<const D: usize>(
    values: Vec<f32>,
    dims: [usize; D],
    rng: &mut impl Rng,
    device: &Device,
) -> Param<Tensor<D>> {
    let mut param = Param::from_data(TensorData::new(values, dims), device);
    param.id = ParamId::from(rng.random::<u64>());
    param
}

/// `n` values drawn i.i.d. from `U(−bound, bound)`.
pub fn uniform(n: usize, bound: f64, rng: &mut impl Rng) -> Vec<f32> {
    let dist = Uniform::new_inclusive(-bound, bound).expect("a finite, non-negative bound");
    (0..n).map(|_| rng.sample(dist) as f32).collect()
}

/// rlkit's `fanin_init` for an `nn.Linear(in_features, out_features)` weight
/// (docs/backbone.md §3.2 and docs/paper-vs-code.md §6.32): `U(±1/√fan)` where rlkit takes `fan = size(0)`,
/// which for a PyTorch linear weight is **out_features**, not in_features. Returned in the
/// `[in, out]` layout.
pub fn fanin_weight(in_features: usize, out_features: usize, rng: &mut impl Rng) -> Vec<f32> {
    uniform(in_features * out_features, 1.0 / (out_features as f64).sqrt(), rng)
}

/// `n` draws of `N(0, std²)` truncated to `±2·std`, each draw outside redrawn until it falls
/// inside: mbrl-lib's `truncated_normal_` (the init of its Gaussian MLPs, docs/methods.md §10.2).
pub fn truncated_normal(n: usize, std: f64, rng: &mut impl Rng) -> Vec<f32> {
    (0..n)
        .map(|_| {
            loop {
                let x = standard_normal(rng);
                if x.abs() <= 2.0 {
                    break (x * std) as f32;
                }
            }
        })
        .collect()
}

/// A (semi-)orthogonal weight with gain 1, as PyTorch's `nn.init.orthogonal_` builds it for the
/// pytorch_sac `weight_init` (docs/dataset.md §2.2): draw a Gaussian matrix of shape
/// `[max(out, in), min(out, in)]`, take the Q factor of its QR decomposition with the signs
/// fixed so that R has a positive diagonal, and lay it out so that the shorter dimension's
/// vectors are orthonormal. Returned in the `[in, out]` layout.
///
/// Q is computed in `f64` by modified Gram–Schmidt, which yields exactly the positive-diagonal-R
/// factor (the one `orthogonal_` produces after its sign correction). Its loss of orthogonality
/// is about `ε_f64 · cond(A)`, far below the `f32` precision the weight is stored in.
pub fn orthogonal_weight(in_features: usize, out_features: usize, rng: &mut impl Rng) -> Vec<f32> {
    let (rows, cols) = (in_features.max(out_features), in_features.min(out_features));
    // Column-major: column j is `a[j*rows..(j+1)*rows]`.
    let mut a: Vec<f64> = (0..rows * cols).map(|_| standard_normal(rng)).collect();
    for j in 0..cols {
        let (done, rest) = a.split_at_mut(j * rows);
        let v = &mut rest[..rows];
        for q in done.chunks_exact(rows) {
            let d = dot(q, v);
            v.iter_mut().zip(q).for_each(|(x, &qi)| *x -= d * qi);
        }
        let norm = dot(v, v).sqrt();
        v.iter_mut().for_each(|x| *x /= norm);
    }
    // `a` holds Q as `cols` orthonormal columns of length `rows`. In PyTorch's `[out, in]` terms
    // the weight is Q (out ≥ in) or Qᵀ (out < in); in the `[in, out]` layout that is Qᵀ or Q.
    let mut w = vec![0.0f32; in_features * out_features];
    for j in 0..cols {
        for i in 0..rows {
            let q = a[j * rows + i] as f32;
            if out_features >= in_features {
                // W_torch[i][j] = Q[i][j] with i < out, j < in → layout [in=j][out=i].
                w[j * out_features + i] = q;
            } else {
                // W_torch = Qᵀ: W_torch[j][i] = Q[i][j] with j < out, i < in → layout [in=i][out=j].
                w[i * out_features + j] = q;
            }
        }
    }
    w
}

/// Dot product with eight independent accumulators (vectorises; fixed order, so deterministic).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ac.remainder().iter().zip(bc.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ac.zip(bc) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    acc.iter().sum::<f64>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use omrl_sim::seeding::stream;

    /// `Wᵀ·W` (or `W·Wᵀ`) of an `[in, out]` weight along its shorter side.
    fn gram_error(w: &[f32], inp: usize, out: usize) -> f64 {
        let k = inp.min(out);
        let at = |i: usize, o: usize| f64::from(w[i * out + o]);
        let mut worst = 0.0f64;
        for p in 0..k {
            for q in 0..k {
                let g: f64 = if out >= inp {
                    (0..out).map(|o| at(p, o) * at(q, o)).sum()
                } else {
                    (0..inp).map(|i| at(i, p) * at(i, q)).sum()
                };
                let target = if p == q { 1.0 } else { 0.0 };
                worst = worst.max((g - target).abs());
            }
        }
        worst
    }

    #[test]
    fn orthogonal_rows_or_columns_are_orthonormal() {
        let mut rng = stream(0, &["test", "orthogonal"]);
        for (inp, out) in [(4, 16), (16, 4), (32, 32), (3, 2)] {
            let w = orthogonal_weight(inp, out, &mut rng);
            assert_eq!(w.len(), inp * out);
            assert!(gram_error(&w, inp, out) < 1e-5, "{inp}x{out}");
        }
    }

    #[test]
    fn orthogonal_is_a_function_of_the_stream() {
        let a = orthogonal_weight(8, 5, &mut stream(3, &["w"]));
        let b = orthogonal_weight(8, 5, &mut stream(3, &["w"]));
        let c = orthogonal_weight(8, 5, &mut stream(4, &["w"]));
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn truncated_normal_stays_within_two_deviations() {
        let w = truncated_normal(4000, 0.25, &mut stream(0, &["truncated"]));
        assert!(w.iter().all(|x| x.abs() <= 0.5));
        let var = w.iter().map(|&x| f64::from(x) * f64::from(x)).sum::<f64>() / w.len() as f64;
        // A standard normal truncated at ±2 has variance 0.774, so std 0.25 gives 0.0484.
        assert!((var - 0.0484).abs() < 0.004, "variance {var}");
    }

    #[test]
    fn fanin_bound_uses_out_features() {
        // 400 inputs, 4 outputs: bound 1/√4 = 0.5 (PyTorch's fan-in convention would give 0.05).
        let w = fanin_weight(400, 4, &mut stream(0, &["fanin"]));
        let max = w.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        assert!(max <= 0.5 && max > 0.45, "max |w| = {max}");
    }
}
