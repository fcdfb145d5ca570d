//! Moving data between host `f32` arrays and burn tensors, and noise from explicit streams.

use burn::tensor::{Device, Tensor, TensorData};
use omrl_kernels::normal::standard_normal;
use rand::Rng;
use rand_distr::Uniform;

/// A 2-D `f32` tensor from row-major data.
pub fn f32_tensor(data: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, shape), device)
}

/// A tensor's values on the host, row-major.
pub fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec::<f32>().expect("a float tensor")
}

/// A one-element tensor's value.
pub fn scalar(t: Tensor<1>) -> f64 {
    f64::from(host(t)[0])
}

/// One standard-normal draw ([`omrl_kernels::normal`]: the same value on every machine).
pub fn normal(rng: &mut (impl Rng + ?Sized)) -> f64 {
    standard_normal(rng)
}

/// `[rows, cols]` standard-normal noise drawn row-major from `rng`.
pub fn normal_noise(rows: usize, cols: usize, rng: &mut impl Rng, device: &Device) -> Tensor<2> {
    let eps = (0..rows * cols).map(|_| normal(rng) as f32).collect();
    f32_tensor(eps, [rows, cols], device)
}

/// `[rows, cols]` draws of U(0, 1) from `rng`.
pub fn uniform_noise(rows: usize, cols: usize, rng: &mut impl Rng, device: &Device) -> Tensor<2> {
    let u = Uniform::new(0.0f32, 1.0).expect("a valid range");
    f32_tensor((0..rows * cols).map(|_| rng.sample(u)).collect(), [rows, cols], device)
}

/// `x / max(‖x‖₂, 1e-12)` row-wise (PyTorch's `F.normalize`; CORRO's unit-norm embeddings,
/// docs/methods.md §3.1).
pub fn l2_normalise(x: Tensor<2>) -> Tensor<2> {
    let norm = super::ops::sqrt(x.clone().square().sum_dim(1)).clamp_min(1e-12);
    x.div(norm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn l2_normalise_gives_unit_rows_and_keeps_zero_rows_finite() {
        let x = l2_normalise(f32_tensor(vec![3.0, 4.0, 0.0, 0.0], [2, 2], &Device::flex()));
        assert_eq!(host(x), vec![0.6, 0.8, 0.0, 0.0]);
    }
}
