//! Env steps/s of every locomotion family under both rapier profiles, against the MuJoCo 4.0.1
//! gymnasium anchors (measured-anchors.md). Run with
//! `cargo run --release -p omrl-sim --example env_speed [STEPS] [ROUNDS]`; each figure is the
//! median of ROUNDS runs of STEPS random-action steps on task 0.

use omrl_sim::locomotion::speed::{bench_families, measure_env_speed, mujoco_anchor};

fn main() {
    let mut args = std::env::args().skip(1).map(|a| a.parse::<usize>().expect("a positive integer"));
    let steps = args.next().unwrap_or(20_000);
    let rounds = args.next().unwrap_or(3);
    println!(
        "{:<32} {:>12} {:>8} {:>14} {:>8}",
        "family/profile", "steps/s", "resets", "MuJoCo anchor", "ratio"
    );
    for (label, family) in bench_families() {
        let mut runs: Vec<_> =
            (0..rounds).map(|r| measure_env_speed(&label, family.as_ref(), 0, steps, r as u64)).collect();
        runs.sort_by(|a, b| a.steps_per_sec.total_cmp(&b.steps_per_sec));
        let median = &runs[rounds / 2];
        let anchor = mujoco_anchor(family.name()).unwrap_or(f64::NAN);
        println!(
            "{:<32} {:>12.0} {:>8} {:>14.0} {:>7.2}x",
            label,
            median.steps_per_sec,
            median.resets,
            anchor,
            median.steps_per_sec / anchor
        );
    }
}
