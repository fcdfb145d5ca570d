//! The custom operations against the kernels they wrap (forward, bit for bit) and against burn's
//! own operations (gradients, to float tolerance).
#![allow(clippy::disallowed_methods)] // burn's own ops are the reference here

use burn::nn::LinearConfig;
use burn::tensor::{Device, Tensor, TensorData};
use omrl_kernels::gemm::{Epilogue, MatRef, gemm_reference};

use super::*;
use crate::nn::host;

fn grid(rows: usize, cols: usize, scale: f32, device: &Device) -> Tensor<2> {
    let v: Vec<f32> = (0..rows * cols).map(|i| scale * (((i * 37) % 23) as f32 / 11.0 - 1.0)).collect();
    Tensor::from_data(TensorData::new(v, [rows, cols]), device)
}

fn close(a: &[f32], b: &[f32], tol: f32) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol * (1.0 + y.abs()))
}

#[test]
fn matmul_is_the_kernel_bit_for_bit_including_transposed_views() {
    let dev = Device::flex();
    let (a, b) = (grid(7, 33, 1.0, &dev), grid(19, 33, 0.5, &dev));
    let got = host(matmul(a.clone(), b.clone().transpose()));
    let (ha, hb) = (host(a), host(b));
    let mut expect = vec![0.0; 7 * 19];
    gemm_reference(
        MatRef::row_major(&ha, 7, 33),
        MatRef::row_major(&hb, 19, 33).t(),
        Epilogue::NONE,
        &mut expect,
    );
    assert_eq!(
        got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        expect.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
}

fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|x| x.to_bits()).collect()
}

/// The fused dense layer gives the bits of the product, burn's broadcast add and burn's ReLU, in
/// its output and in the gradients of its input, weight and bias.
#[test]
fn fused_linear_layers_are_the_separate_operations_bit_for_bit() {
    let dev = Device::flex().autodiff();
    let layer = LinearConfig::new(33, 19).init(&dev);
    for relu_on in [false, true] {
        let x = grid(40, 33, 1.5, &dev).require_grad();
        let fused = if relu_on { linear_relu(x.clone(), &layer) } else { linear(x.clone(), &layer) };
        let x2 = grid(40, 33, 1.5, &dev).require_grad();
        let bias = layer.bias.as_ref().expect("a bias").val();
        let separate = matmul(x2.clone(), layer.weight.val()) + bias.unsqueeze_dim(0);
        let separate = if relu_on { burn::tensor::activation::relu(separate) } else { separate };
        assert_eq!(bits(&host(fused.clone())), bits(&host(separate.clone())), "forward, relu {relu_on}");
        let g = (fused.clone() * fused).sum().backward();
        let g2 = (separate.clone() * separate).sum().backward();
        assert_eq!(bits(&host(x.grad(&g).unwrap())), bits(&host(x2.grad(&g2).unwrap())), "input gradient");
        let (w, b) = (layer.weight.val(), layer.bias.as_ref().unwrap().val());
        assert_eq!(bits(&host(w.grad(&g).unwrap())), bits(&host(w.grad(&g2).unwrap())), "weight gradient");
        assert_eq!(bits(&host(b.grad(&g).unwrap())), bits(&host(b.grad(&g2).unwrap())), "bias gradient");
    }
}

#[test]
fn matmul_gradients_match_burns() {
    let dev = Device::flex().autodiff();
    let (a, b) = (grid(5, 9, 1.0, &dev).require_grad(), grid(9, 4, 0.7, &dev).require_grad());
    let g = matmul(a.clone(), b.clone()).tanh().sum().backward();
    let (ga, gb) = (host(a.grad(&g).unwrap()), host(b.grad(&g).unwrap()));
    let (a2, b2) = (grid(5, 9, 1.0, &dev).require_grad(), grid(9, 4, 0.7, &dev).require_grad());
    let g2 = a2.clone().matmul(b2.clone()).tanh().sum().backward();
    assert!(close(&ga, &host(a2.grad(&g2).unwrap()), 1e-5));
    assert!(close(&gb, &host(b2.grad(&g2).unwrap()), 1e-5));
}

#[test]
fn unary_ops_are_the_portable_functions_and_differentiate_like_burns() {
    let dev = Device::flex().autodiff();
    type Pair = (fn(Tensor<2>) -> Tensor<2>, fn(Tensor<2>) -> Tensor<2>, Unary);
    let cases: [Pair; 6] = [
        (exp, |x| x.exp(), Unary::Exp),
        (|x| log(x.abs() + 0.5), |x| (x.abs() + 0.5).log(), Unary::Ln),
        (|x| log1p(x.abs()), |x| x.abs().log1p(), Unary::Ln1p),
        (tanh, |x| x.tanh(), Unary::Tanh),
        (|x| sqrt(x.abs() + 0.1), |x| (x.abs() + 0.1).sqrt(), Unary::Sqrt),
        (sigmoid, burn::tensor::activation::sigmoid, Unary::Sigmoid),
    ];
    for (ours, burns, op) in cases {
        let x = grid(6, 7, 2.0, &dev).require_grad();
        let y = ours(x.clone());
        let values = host(y.clone());
        let g = (y * grid(6, 7, 1.0, &dev)).sum().backward();
        let x2 = grid(6, 7, 2.0, &dev).require_grad();
        let y2 = burns(x2.clone());
        assert!(close(&values, &host(y2.clone()), 1e-6), "{op:?} values");
        let g2 = (y2 * grid(6, 7, 1.0, &dev)).sum().backward();
        assert!(close(&host(x.grad(&g).unwrap()), &host(x2.grad(&g2).unwrap()), 1e-5), "{op:?} gradient");
    }
    // Forward values are exactly the kernel crate's.
    let x = host(grid(3, 3, 2.0, &Device::flex()));
    let y = host(tanh(grid(3, 3, 2.0, &Device::flex())));
    assert!(x.iter().zip(&y).all(|(x, y)| math::tanhf(*x).to_bits() == y.to_bits()));
}

#[test]
fn softplus_is_stable_and_its_gradient_is_the_sigmoid() {
    let dev = Device::flex().autodiff();
    let x = Tensor::<2>::from_data(TensorData::new(vec![-100.0f32, -1.0, 0.0, 2.0, 100.0], [1, 5]), &dev)
        .require_grad();
    let y = softplus(x.clone());
    let values = host(y.clone());
    assert_eq!(values[4], 100.0);
    assert!(values[0] > 0.0 && values[0] < 1e-40);
    assert!((values[2] - std::f32::consts::LN_2).abs() < 1e-7);
    let g = y.sum().backward();
    let grad = host(x.grad(&g).unwrap());
    for (xv, gv) in [-100.0f32, -1.0, 0.0, 2.0, 100.0].iter().zip(&grad) {
        assert!((gv - math::sigmoidf(*xv)).abs() < 1e-6, "softplus'({xv}) = {gv}");
    }
}

#[test]
fn linear_is_matmul_plus_bias() {
    let dev = Device::flex();
    let layer = Linear {
        weight: burn::module::Param::from_tensor(grid(3, 2, 1.0, &dev)),
        bias: Some(burn::module::Param::from_tensor(grid(1, 2, 1.0, &dev).reshape([2]))),
    };
    let x = grid(4, 3, 1.0, &dev);
    let expect = host(layer.forward(x.clone()));
    assert!(close(&host(linear(x, &layer)), &expect, 1e-6));
}
