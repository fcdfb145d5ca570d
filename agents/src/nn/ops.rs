//! The tensor operations whose rounding could depend on the CPU, as burn custom operations on
//! [`omrl_kernels`] (docs/determinism.md §Custom operations).
//!
//! burn-flex computes matrix products with the `gemm` crate, which picks AVX-512, AVX2 or NEON
//! micro-kernels and cache-sized blocks at run time (each with its own accumulation order), and
//! evaluates `exp`, `ln`, `tanh`, … with the platform's libm. [`PortableOps`] is a burn backend
//! extension whose Flex implementation calls the fixed-order [`omrl_kernels::gemm`] and the
//! portable [`omrl_kernels::math`] instead, and whose autodiff implementation registers backward
//! passes made only of these operations and exactly rounded elementwise ones. Networks keep burn's
//! `Tensor` API and autodiff; they call the free functions below where they would call
//! `Tensor::matmul`, `Tensor::exp`, `activation::sigmoid`, … (the workspace's clippy
//! configuration forbids those, so no call site can bypass this module).
//!
//! A dense layer (`Linear`, optionally followed by a ReLU) is one operation, [`linear`] and
//! [`linear_relu`]: the kernel adds the bias and applies the ReLU in the product's epilogue, and the
//! backward pass is the separate operations' (docs/determinism.md §Fused dense layers), so fusing
//! changes no bit and saves two passes over each layer's output.
//!
//! Reductions (`sum`, `mean`, `sum_dim`) stay burn-flex's: with its `simd` feature off (see
//! `agents/Cargo.toml`) every one is a sequential loop in index order.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind, binary, unary};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::{
    Autodiff, Backend, Dispatch, Flex, TensorMetadata, backend_extension, tensor::FloatTensor,
};
use burn::nn::Linear;
use burn::tensor::{DType, Shape, Tensor, TensorData};
use omrl_kernels::gemm::{Epilogue, MatRef, product};
use omrl_kernels::math;
use rayon::prelude::*;

/// An elementwise function computed by [`PortableOps::portable_unary`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unary {
    /// `eˣ`.
    Exp,
    /// `ln x`.
    Ln,
    /// `ln(1 + x)`.
    Ln1p,
    /// `tanh x`.
    Tanh,
    /// `√x` (exact in IEEE 754; owned here for its backward, which burn computes with `powf`).
    Sqrt,
    /// `1 / (1 + e⁻ˣ)`.
    Sigmoid,
    /// `ln(1 + eˣ)`, computed stably as `max(x, 0) + ln(1 + e^{−|x|})`; its derivative is the
    /// sigmoid everywhere (also at 0, where the composed form's `|x|` would give 0).
    Softplus,
}

impl Unary {
    fn apply(self, x: f32) -> f32 {
        match self {
            Unary::Exp => math::expf(x),
            Unary::Ln => math::lnf(x),
            Unary::Ln1p => math::ln_1pf(x),
            Unary::Tanh => math::tanhf(x),
            Unary::Sqrt => x.sqrt(),
            Unary::Sigmoid => math::sigmoidf(x),
            Unary::Softplus => math::softplusf(x),
        }
    }

    /// The same function in `f64` (the hand-value tests of the losses run in double precision).
    fn apply_f64(self, x: f64) -> f64 {
        match self {
            Unary::Exp => math::exp(x),
            Unary::Ln => math::ln(x),
            Unary::Ln1p => math::ln_1p(x),
            Unary::Tanh => math::tanh(x),
            Unary::Sqrt => x.sqrt(),
            Unary::Sigmoid => 1.0 / (1.0 + math::exp(-x)),
            Unary::Softplus => x.max(0.0) + math::ln_1p(math::exp(-x.abs())),
        }
    }

    /// Whether the backward pass reads the output (else the input).
    fn backward_reads_output(self) -> bool {
        matches!(self, Unary::Exp | Unary::Tanh | Unary::Sqrt | Unary::Sigmoid)
    }

    /// `∂L/∂x` from `∂L/∂y` and the saved tensor (`y` or `x`, [`Self::backward_reads_output`]).
    fn backward<B: Backend + PortableOps>(
        self,
        grad: FloatTensor<B>,
        saved: FloatTensor<B>,
    ) -> FloatTensor<B> {
        match self {
            Unary::Exp => B::float_mul(grad, saved),
            Unary::Ln => B::float_div(grad, saved),
            Unary::Ln1p => B::float_div(grad, B::float_add_scalar(saved, 1.0.into())),
            Unary::Tanh => {
                let one_minus_y2 =
                    B::float_add_scalar(B::float_neg(B::float_mul(saved.clone(), saved)), 1.0.into());
                B::float_mul(grad, one_minus_y2)
            }
            Unary::Sqrt => B::float_div(grad, B::float_mul_scalar(saved, 2.0.into())),
            Unary::Sigmoid => {
                let one_minus_y = B::float_add_scalar(B::float_neg(saved.clone()), 1.0.into());
                B::float_mul(grad, B::float_mul(saved, one_minus_y))
            }
            Unary::Softplus => B::float_mul(grad, B::portable_unary(saved, Unary::Sigmoid)),
        }
    }
}

/// Operations computed by omrl's portable kernels: the same bits on every CPU.
#[backend_extension(Flex, Autodiff)]
pub trait PortableOps: Backend {
    /// `lhs · rhs` for `[M, K] · [K, N]` with the fixed accumulation order of [`omrl_kernels::gemm`].
    fn portable_matmul(lhs: FloatTensor<Self>, rhs: FloatTensor<Self>) -> FloatTensor<Self>;

    /// `x · weight + bias` for `[M, K] · [K, N] + [N]`, then the ReLU if `relu`: the bias and ReLU
    /// in the product's epilogue, the same bits as the separate operations.
    fn portable_linear(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        relu: bool,
    ) -> FloatTensor<Self>;

    /// `op` applied to every element.
    fn portable_unary(x: FloatTensor<Self>, op: Unary) -> FloatTensor<Self>;
}

/// A 2-D `f32` tensor's storage as a strided matrix view (a copy only for negative strides).
fn with_matrix<R>(t: &FlexTensor, what: &str, f: impl FnOnce(MatRef) -> R) -> R {
    assert_eq!(t.dtype(), DType::F32, "portable matmul: {what} must be f32, got {:?}", t.dtype());
    let layout = t.layout();
    assert_eq!(layout.num_dims(), 2, "portable matmul: {what} must be 2-D, got shape {:?}", layout.shape());
    if layout.strides().iter().any(|&s| s < 0) {
        return with_matrix(&t.to_contiguous(), what, f);
    }
    let [rows, cols] = [layout.shape()[0], layout.shape()[1]];
    let [rs, cs] = [layout.strides()[0] as usize, layout.strides()[1] as usize];
    let data = &t.storage::<f32>()[layout.start_offset()..];
    f(MatRef::new(data, rows, cols, rs, cs))
}

/// Elements per parallel chunk of an elementwise op (fixed, so chunking never depends on threads).
const ELEMENTWISE_CHUNK: usize = 1 << 14;

/// `f` applied to every element, in parallel over fixed chunks (elementwise, so the split
/// cannot change a result).
fn map_in_place<E: Copy + Send + Sync>(values: &mut [E], f: impl Fn(E) -> E + Sync) {
    let apply = |chunk: &mut [E]| chunk.iter_mut().for_each(|x| *x = f(*x));
    if values.len() > ELEMENTWISE_CHUNK {
        values.par_chunks_mut(ELEMENTWISE_CHUNK).for_each(apply);
    } else {
        apply(values);
    }
}

/// [`PortableOps::portable_unary`] on Flex for one element type.
fn map_flex<E>(x: FlexTensor, f: impl Fn(E) -> E + Sync) -> FlexTensor
where
    E: burn::tensor::Element + bytemuck::Pod + Send + Sync,
{
    let mut x = x.to_contiguous();
    let shape = x.layout().shape().clone();
    if x.is_unique() && x.layout().start_offset() == 0 {
        let n = shape.num_elements();
        map_in_place(&mut x.storage_mut::<E>()[..n], f);
        return x.with_layout(Layout::contiguous(shape));
    }
    let (start, end) = x.layout().contiguous_offsets().expect("a contiguous tensor");
    let mut values = x.storage::<E>()[start..end].to_vec();
    map_in_place(&mut values, f);
    FlexTensor::from_data(TensorData::new(values, shape))
}

/// `epilogue(a · b)` as a Flex tensor (shapes come from the views, so a non-2-D operand is refused
/// by `with_matrix`'s message).
fn flex_product(lhs: &FlexTensor, rhs: &FlexTensor, epilogue: Epilogue) -> FlexTensor {
    FlexTensor::from_data(with_matrix(lhs, "the left operand", |a| {
        with_matrix(rhs, "the right operand", |b| {
            TensorData::new(product(a, b, epilogue), [a.rows(), b.cols()])
        })
    }))
}

impl PortableOps for Flex {
    fn portable_matmul(lhs: FlexTensor, rhs: FlexTensor) -> FlexTensor {
        flex_product(&lhs, &rhs, Epilogue::NONE)
    }

    fn portable_linear(x: FlexTensor, weight: FlexTensor, bias: FlexTensor, relu: bool) -> FlexTensor {
        let bias = bias.to_contiguous();
        assert_eq!(bias.dtype(), DType::F32, "portable linear: the bias must be f32, got {:?}", bias.dtype());
        let shape = bias.layout().shape();
        assert_eq!(shape.num_dims(), 1, "portable linear: the bias must be 1-D, got shape {shape:?}");
        let (start, end) = bias.layout().contiguous_offsets().expect("a contiguous tensor");
        let values = &bias.storage::<f32>()[start..end];
        flex_product(&x, &weight, Epilogue { bias: Some(values), relu })
    }

    fn portable_unary(x: FlexTensor, op: Unary) -> FlexTensor {
        match x.dtype() {
            DType::F32 => map_flex::<f32>(x, |v| op.apply(v)),
            DType::F64 => map_flex::<f64>(x, |v| op.apply_f64(v)),
            other => panic!("portable {op:?}: expected an f32 or f64 tensor, got {other:?}"),
        }
    }
}

#[derive(Debug)]
struct MatmulBackward;

impl<B: Backend + PortableOps> Backward<B, 2> for MatmulBackward {
    /// `(lhs if rhs needs a gradient, rhs if lhs needs one)`.
    type State = (Option<FloatTensor<B>>, Option<FloatTensor<B>>);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let (lhs, rhs) = ops.state;
        binary::<B, _, _>(
            ops.parents,
            ops.node,
            grads,
            |grad| B::portable_matmul(grad, B::float_transpose(rhs.expect("saved for the lhs gradient"))),
            |grad| B::portable_matmul(B::float_transpose(lhs.expect("saved for the rhs gradient")), grad),
        );
    }
}

/// The backward of [`PortableOps::portable_linear`]: the ReLU's (burn's `relu_backward`), then the
/// bias add's (burn's broadcast reduction, `sum_dim` over the rows) and the product's.
#[derive(Debug)]
struct LinearBackward;

impl<B: Backend + PortableOps> Backward<B, 3> for LinearBackward {
    /// `(x if the weight needs a gradient, the weight if x needs one, the output if a ReLU followed)`.
    type State = (Option<FloatTensor<B>>, Option<FloatTensor<B>>, Option<FloatTensor<B>>);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_x, node_weight, node_bias] = ops.parents;
        let (x, weight, output) = ops.state;
        let grad = grads.consume::<B>(&ops.node);
        let grad = match output {
            Some(output) => B::relu_backward(output, grad),
            None => grad,
        };
        if let Some(node) = node_bias {
            let columns = grad.shape()[1];
            let sum = B::float_sum_dim(grad.clone(), 0);
            grads.register::<B>(node.id, B::float_reshape(sum, Shape::new([columns])));
        }
        if let Some(node) = node_weight {
            let x = B::float_transpose(x.expect("saved for the weight gradient"));
            grads.register::<B>(node.id, B::portable_matmul(x, grad.clone()));
        }
        if let Some(node) = node_x {
            let weight = B::float_transpose(weight.expect("saved for the input gradient"));
            grads.register::<B>(node.id, B::portable_matmul(grad, weight));
        }
    }
}

#[derive(Debug)]
struct UnaryBackward(Unary);

impl<B: Backend + PortableOps> Backward<B, 1> for UnaryBackward {
    /// The output or the input, as the op's derivative needs.
    type State = FloatTensor<B>;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let saved = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| self.0.backward::<B>(grad, saved));
    }
}

impl<B: Backend + PortableOps, C: CheckpointStrategy> PortableOps for Autodiff<B, C> {
    fn portable_matmul(lhs: FloatTensor<Self>, rhs: FloatTensor<Self>) -> FloatTensor<Self> {
        let (lhs_tracked, rhs_tracked) = (lhs.is_tracked(), rhs.is_tracked());
        let prepared = MatmulBackward.prepare::<C>([lhs.node(), rhs.node()]).compute_bound().stateful();
        let (lhs, rhs) = (lhs.into_primitive(), rhs.into_primitive());
        match prepared {
            OpsKind::Tracked(prep) => {
                let state = (rhs_tracked.then(|| lhs.clone()), lhs_tracked.then(|| rhs.clone()));
                prep.finish(state, B::portable_matmul(lhs, rhs))
            }
            OpsKind::UnTracked(prep) => prep.finish(B::portable_matmul(lhs, rhs)),
        }
    }

    fn portable_linear(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        relu: bool,
    ) -> FloatTensor<Self> {
        let (x_tracked, weight_tracked) = (x.is_tracked(), weight.is_tracked());
        let prepared =
            LinearBackward.prepare::<C>([x.node(), weight.node(), bias.node()]).compute_bound().stateful();
        let (x, weight, bias) = (x.into_primitive(), weight.into_primitive(), bias.into_primitive());
        match prepared {
            OpsKind::Tracked(prep) => {
                let saved = (weight_tracked.then(|| x.clone()), x_tracked.then(|| weight.clone()));
                let y = B::portable_linear(x, weight, bias, relu);
                prep.finish((saved.0, saved.1, relu.then(|| y.clone())), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::portable_linear(x, weight, bias, relu)),
        }
    }

    fn portable_unary(x: FloatTensor<Self>, op: Unary) -> FloatTensor<Self> {
        let prepared = UnaryBackward(op).prepare::<C>([x.node()]).compute_bound().stateful();
        let x = x.into_primitive();
        match prepared {
            OpsKind::Tracked(prep) => {
                if op.backward_reads_output() {
                    let y = B::portable_unary(x, op);
                    prep.finish(y.clone(), y)
                } else {
                    let y = B::portable_unary(x.clone(), op);
                    prep.finish(x, y)
                }
            }
            OpsKind::UnTracked(prep) => prep.finish(B::portable_unary(x, op)),
        }
    }
}

/// `lhs · rhs` (`[M, K] · [K, N]`) with a fixed accumulation order (replaces `Tensor::matmul`).
pub fn matmul(lhs: Tensor<2>, rhs: Tensor<2>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as PortableOps>::portable_matmul(
        lhs.into_dispatch(),
        rhs.into_dispatch(),
    ))
}

/// `x · W + b` for a burn [`Linear`] layer (replaces `Linear::forward`), the bias added in the
/// product's epilogue.
pub fn linear(x: Tensor<2>, layer: &Linear) -> Tensor<2> {
    dense(x, layer, false)
}

/// `relu(x · W + b)` for a burn [`Linear`] layer: the bias and the ReLU in the product's epilogue,
/// the same bits as [`linear`] followed by `activation::relu`.
pub fn linear_relu(x: Tensor<2>, layer: &Linear) -> Tensor<2> {
    dense(x, layer, true)
}

fn dense(x: Tensor<2>, layer: &Linear, relu: bool) -> Tensor<2> {
    match &layer.bias {
        Some(bias) => Tensor::from_dispatch(<Dispatch as PortableOps>::portable_linear(
            x.into_dispatch(),
            layer.weight.val().into_dispatch(),
            bias.val().into_dispatch(),
            relu,
        )),
        None if relu => burn::tensor::activation::relu(matmul(x, layer.weight.val())),
        None => matmul(x, layer.weight.val()),
    }
}

fn map<const D: usize>(x: Tensor<D>, op: Unary) -> Tensor<D> {
    Tensor::from_dispatch(<Dispatch as PortableOps>::portable_unary(x.into_dispatch(), op))
}

/// `eˣ` elementwise.
pub fn exp<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    map(x, Unary::Exp)
}

/// `ln x` elementwise.
pub fn log<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    map(x, Unary::Ln)
}

/// `ln(1 + x)` elementwise.
pub fn log1p<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    map(x, Unary::Ln1p)
}

/// `tanh x` elementwise.
pub fn tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    map(x, Unary::Tanh)
}

/// `√x` elementwise, with the backward `g / (2√x)`.
pub fn sqrt<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    map(x, Unary::Sqrt)
}

/// The logistic function elementwise.
pub fn sigmoid<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    map(x, Unary::Sigmoid)
}

/// `ln(1 + eˣ)` elementwise, stable for any `x` (BRAC's `utils.softplus`, PyTorch's
/// `F.softplus`); its gradient is the sigmoid.
pub fn softplus<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    map(x, Unary::Softplus)
}

#[cfg(test)]
mod tests;
