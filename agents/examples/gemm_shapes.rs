//! Matrix-product throughput on the shapes of a CSRO point-robot `paper` step
//! (results/bench/csro-speed.md): omrl's fixed-order kernel (`nn::ops::matmul`, on the path
//! `OMRL_ISA` or the CPU selects) beside burn-flex's `gemm`, which it replaced, in one run.
//! `tA`/`tB` mark a transposed (strided) operand, as the backward passes' `x^T·g` and `g·W^T` use
//! them. Rows marked `+bias+relu` time a whole dense layer: burn-flex's product, broadcast add and
//! ReLU against omrl's fused `nn::ops::linear_relu` (docs/determinism.md §Fused dense layers).
//!
//! glibc is told to keep freed memory, as `omrl` does, so fresh outputs do not page-fault.
//!
//! ```sh
//! cargo run --release -p omrl-agents --example gemm_shapes [REPEATS]
//! ```

use burn::module::Param;
use burn::nn::Linear;
use burn::tensor::{Device, Int, Tensor};
use omrl_agents::nn::ops;
use std::time::Instant;

/// The best of `repeats` timings of `f` (after one warm-up call), seconds.
fn best_time(repeats: usize, f: impl Fn()) -> f64 {
    f();
    (0..repeats)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .fold(f64::MAX, f64::min)
}

/// Times `[m, k] @ [k, n]` (each operand optionally a transposed view) with both kernels and
/// prints their best GFLOP/s and the ratio.
#[allow(clippy::disallowed_methods)] // burn-flex's matmul is the baseline measured here
fn compare(m: usize, k: usize, n: usize, trans_a: bool, trans_b: bool, repeats: usize, dev: &Device) {
    let ramp = |rows: usize, cols: usize| {
        Tensor::<1, Int>::arange(0..(rows * cols) as i64, dev)
            .float()
            .reshape([rows, cols])
            .div_scalar((rows * cols) as f64)
    };
    let a: Tensor<2> = if trans_a { ramp(k, m).transpose() } else { ramp(m, k) };
    let b: Tensor<2> = if trans_b { ramp(n, k).transpose() } else { ramp(k, n) };
    let flex = best_time(repeats, || drop(a.clone().matmul(b.clone()).into_data()));
    let ours = best_time(repeats, || drop(ops::matmul(a.clone(), b.clone()).into_data()));
    let row = |label: &str, flex: f64, ours: f64| {
        let gflops = |t: f64| 2.0 * (m * n * k) as f64 / t / 1e9;
        println!(
            "| {m} × {k} @ {k} × {n} | {} | {label} | {:.2} | {:.0} | {:.2} | {:.0} | {:.2} |",
            match (trans_a, trans_b) {
                (true, _) => "tA",
                (_, true) => "tB",
                _ => "",
            },
            flex * 1e3,
            gflops(flex),
            ours * 1e3,
            gflops(ours),
            flex / ours,
        );
    };
    row("", flex, ours);
    if !trans_a && !trans_b {
        let bias = ramp(1, n).reshape([n]);
        let layer =
            Linear { weight: Param::from_tensor(b.clone()), bias: Some(Param::from_tensor(bias.clone())) };
        let flex = best_time(repeats, || {
            let y = a.clone().matmul(b.clone()) + bias.clone().unsqueeze_dim(0);
            drop(burn::tensor::activation::relu(y).into_data())
        });
        let ours = best_time(repeats, || drop(ops::linear_relu(a.clone(), &layer).into_data()));
        row("+bias+relu", flex, ours);
    }
}

fn main() {
    let repeats = std::env::args().nth(1).map_or(15, |r| r.parse().expect("REPEATS is a number"));
    omrl_agents::alloc::retain_freed_memory();
    let dev = Device::flex();
    println!("kernel path: {}\n", omrl_kernels::isa::active().name());
    println!(
        "| shape | operand | epilogue | burn-flex best ms | GFLOP/s | omrl best ms | GFLOP/s | speed-up |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (m, k, n, ta, tb) in [
        // Encoder and q_ψ on T·N = 16,384 context rows, 200-wide hidden layers.
        (16384, 200, 200, false, false),
        (16384, 200, 200, false, true),
        (200, 16384, 200, true, false),
        (16384, 5, 200, false, false),
        (16384, 200, 40, false, false),
        // Critics, V and the policy on T·B = 4,096 rows, 256-wide hidden layers.
        (4096, 256, 256, false, false),
        (4096, 256, 256, false, true),
        (256, 4096, 256, true, false),
        // A large square product: near the machine's peak.
        (2048, 2048, 2048, false, false),
    ] {
        compare(m, k, n, ta, tb, repeats, &dev);
    }
}
