//! The product kernel alone, on the shapes of the training steps (docs/determinism.md §Matrix
//! products): GFLOP/s, best and median of REPEATS calls after one warm-up, on the path `OMRL_ISA`
//! or the CPU selects, with `RAYON_NUM_THREADS` threads. No burn, no allocation in the timed
//! calls: the tool for comparing two builds of the kernel, run alternately on one machine
//! (results/bench/vs-pytorch.md, "On an Intel Ice Lake"). `tA` marks a transposed `a`, as the
//! weight gradients' `xᵀ·g` reads it.
//!
//! ```sh
//! cargo run --release -p omrl-kernels --example gemm_rates [REPEATS [SHAPE]]   # SHAPE: e.g. 200x16384x200
//! ```

use std::time::Instant;

use omrl_kernels::gemm::{MatRef, gemm};

/// `(m, k, n, a transposed)`: the point-robot `paper` step's encoder on 16,384 context rows, the
/// critics on 4,096 rows, their weight gradients, and a large square product.
const SHAPES: [(usize, usize, usize, bool); 8] = [
    (16384, 200, 200, false),
    (16384, 200, 40, false),
    (16384, 5, 200, false),
    (200, 16384, 200, true),
    (4096, 256, 256, false),
    (256, 4096, 256, true),
    (1024, 1024, 1024, false),
    (2048, 2048, 2048, false),
];

fn main() {
    let mut args = std::env::args().skip(1);
    let repeats: usize = args.next().map_or(15, |r| r.parse().expect("REPEATS is a number"));
    let only = args.next();
    println!("kernel path {}, {} threads", omrl_kernels::isa::active().name(), rayon::current_num_threads());
    for (m, k, n, transposed) in SHAPES {
        let name = format!("{m}x{k}x{n}");
        if only.as_ref().is_some_and(|o| *o != name) {
            continue;
        }
        let a: Vec<f32> = (0..m * k).map(|i| (i % 97) as f32 / 97.0).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i % 89) as f32 / 89.0).collect();
        let a_view = if transposed { MatRef::row_major(&a, k, m).t() } else { MatRef::row_major(&a, m, k) };
        let b_view = MatRef::row_major(&b, k, n);
        let mut out = vec![0.0f32; m * n];
        gemm(a_view, b_view, &mut out);
        let mut times: Vec<f64> = (0..repeats.max(1))
            .map(|_| {
                let start = Instant::now();
                gemm(a_view, b_view, &mut out);
                start.elapsed().as_secs_f64()
            })
            .collect();
        times.sort_by(f64::total_cmp);
        let rate = |t: f64| 2.0 * (m * k * n) as f64 / t / 1e9;
        println!(
            "{name}{}: best {:.0} median {:.0} GFLOP/s",
            if transposed { " tA" } else { "" },
            rate(times[0]),
            rate(times[times.len() / 2])
        );
    }
}
