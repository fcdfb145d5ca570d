//! burn-flex matmul throughput on the shapes of a CSRO point-robot `paper` step
//! (results/bench/csro-speed.md): what the gemm underneath reaches on each shape alone, to set
//! against the whole step's achieved GFLOP/s. `tA`/`tB` mark a transposed (strided) operand, as
//! the backward passes' `x^T·g` and `g·W^T` use them.
//!
//! glibc is told to keep freed memory, as `omrl` does, so fresh outputs do not page-fault.
//!
//! ```sh
//! cargo run --release -p omrl-agents --example gemm_shapes [REPEATS]
//! ```

use burn::tensor::{Device, Tensor};
use std::time::Instant;

/// Times `[m, k] @ [k, n]` (each operand optionally a transposed view) `repeats` times and prints
/// the mean and the best time with the best's GFLOP/s.
fn time_matmul(m: usize, k: usize, n: usize, trans_a: bool, trans_b: bool, repeats: usize, dev: &Device) {
    let a: Tensor<2> =
        if trans_a { Tensor::ones([k, m], dev).transpose() } else { Tensor::ones([m, k], dev) };
    let b: Tensor<2> =
        if trans_b { Tensor::ones([n, k], dev).transpose() } else { Tensor::ones([k, n], dev) };
    let _ = a.clone().matmul(b.clone()).into_data();
    let times: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            let _ = a.clone().matmul(b.clone()).into_data();
            start.elapsed().as_secs_f64()
        })
        .collect();
    let best = times.iter().copied().fold(f64::MAX, f64::min);
    let mean = times.iter().sum::<f64>() / repeats as f64;
    let gflops = 2.0 * (m * n * k) as f64 / best / 1e9;
    println!(
        "| {m} × {k} @ {k} × {n} | {} | {} | {:.2} | {:.2} | {gflops:.0} |",
        if trans_a { "tA" } else { "" },
        if trans_b { "tB" } else { "" },
        mean * 1e3,
        best * 1e3
    );
}

fn main() {
    let repeats = std::env::args().nth(1).map_or(15, |r| r.parse().expect("REPEATS is a number"));
    omrl_agents::alloc::retain_freed_memory();
    let dev = Device::flex();
    println!("| shape | | | mean ms | best ms | best GFLOP/s |\n|---|---|---|---|---|---|");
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
        time_matmul(m, k, n, ta, tb, repeats, &dev);
    }
}
