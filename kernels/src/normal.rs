//! Standard-normal draws computed only with [`crate::math`] (docs/determinism.md §Random draws).
//!
//! `rand_distr::StandardNormal` evaluates `exp`/`ln` through `num-traits`, which reaches the
//! platform's libm whenever any crate in the build enables `num-traits/std`; its ziggurat's
//! accept/reject decisions could then differ between machines. This sampler is Box–Muller on two
//! uniforms, one normal per call (the sine half is dropped so each call consumes exactly two `u64`s).

use rand::Rng;

use crate::math;

/// One `N(0, 1)` draw: `√(−2 ln u₁) · cos(2π u₂)` with `u₁ ∈ (0, 1]`, `u₂ ∈ [0, 1)`.
pub fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    (-2.0 * math::ln(u1)).sqrt() * math::cos(std::f64::consts::TAU * u2)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn moments_are_standard_normal() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        let tail = xs.iter().filter(|x| x.abs() > 1.96).count() as f64 / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert!((tail - 0.05).abs() < 0.003, "two-sided 5% tail {tail}");
        assert!(xs.iter().all(|x| x.is_finite()));
    }
}
