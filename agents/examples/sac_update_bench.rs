//! Times SAC updates at a given config on Point-Robot dimensions (obs 2, action 2).
//!
//! `cargo run --release -p omrl-agents --example sac_update_bench -- [paper|fast|ci] [iters]`
//!
//! Applies [`omrl_agents::alloc::retain_freed_memory`] unless `OMRL_DEFAULT_MALLOC` is set (to
//! measure its effect). Use `RAYON_NUM_THREADS` to pick the thread count.

use omrl_agents::sac::{SacConfig, bench_update};

fn main() {
    if std::env::var_os("OMRL_DEFAULT_MALLOC").is_none() {
        omrl_agents::alloc::retain_freed_memory();
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cfg = match args.first().map(String::as_str).unwrap_or("paper") {
        "paper" => SacConfig::paper(),
        "fast" => SacConfig::fast(),
        "ci" => SacConfig::ci(),
        other => panic!("unknown config `{other}` (paper, fast, ci)"),
    };
    let iters = args.get(1).map_or(20, |s| s.parse().expect("iters is a number"));
    let r = bench_update(&cfg, 2, 2, iters);
    println!(
        "hidden {} batch {}: {:.2} ms/update ({} updates, {:.1} GFLOP/update, {:.0} GFLOP/s, {} rayon threads)",
        cfg.hidden_dim,
        cfg.batch_size,
        r.per_update.as_secs_f64() * 1e3,
        r.iters,
        r.flops / 1e9,
        r.gflops(),
        rayon::current_num_threads()
    );
}
