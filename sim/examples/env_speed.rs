//! Env steps/s of every locomotion family under both rapier profiles (and on MuJoCo through pyo3
//! with `--features mujoco`), against MuJoCo: the same-process MuJoCo figure when measured, else
//! the gymnasium anchor of docs/anchors.md §MuJoCo. Run with
//! `cargo run --release -p omrl-sim [--features mujoco] --example env_speed [STEPS] [ROUNDS]`;
//! each figure is the median of ROUNDS runs of STEPS random-action steps on task 0.

use std::collections::BTreeMap;

use omrl_sim::locomotion::speed::{EnvSpeed, bench_families, measure_env_speed, mujoco_anchor};

fn main() {
    let mut args = std::env::args().skip(1).map(|a| a.parse::<usize>().expect("a positive integer"));
    let steps = args.next().unwrap_or(20_000);
    let rounds = args.next().unwrap_or(3);
    let mut rows: Vec<(String, String, EnvSpeed)> = Vec::new();
    for (label, family) in bench_families() {
        let mut runs: Vec<EnvSpeed> =
            (0..rounds).map(|r| measure_env_speed(&label, family.as_ref(), 0, steps, r as u64)).collect();
        runs.sort_by(|a, b| a.steps_per_sec.total_cmp(&b.steps_per_sec));
        rows.push((family.name().to_owned(), label, runs.swap_remove(rounds / 2)));
    }
    let mujoco: BTreeMap<&str, f64> =
        rows.iter().filter(|r| r.1.ends_with("/mujoco")).map(|r| (r.0.as_str(), r.2.steps_per_sec)).collect();
    println!(
        "{:<36} {:>10} {:>7} {:>12} {:>7}  against",
        "family/backend", "steps/s", "resets", "MuJoCo", "ratio"
    );
    for (family, label, s) in &rows {
        let (base, what) = match mujoco.get(family.as_str()) {
            Some(&m) => (m, "MuJoCo 4.0.1 via pyo3, this run"),
            None => (mujoco_anchor(family).unwrap_or(f64::NAN), "gymnasium anchor"),
        };
        println!(
            "{label:<36} {:>10.0} {:>7} {base:>12.0} {:>6.2}x  {what}",
            s.steps_per_sec,
            s.resets,
            s.steps_per_sec / base
        );
    }
}
