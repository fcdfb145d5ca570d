//! `omrl bench …`: speed measurements, printed as Markdown (or JSON). Timings live here, never in
//! tests; ratios are taken against a baseline measured in the same process.

use clap::Subcommand;
use omrl_sim::locomotion::speed::{measure_env_speed, mujoco_anchor};
use serde::Serialize;

/// `omrl bench` subcommands.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Env steps per second under uniform random actions, task 0, one thread: Point-Robot and
    /// every locomotion family on each rapier profile (and MuJoCo with `--features mujoco`).
    Env {
        /// Families (or family/backend labels) to measure (default: all).
        families: Vec<String>,
        /// Env steps per family.
        #[arg(long, default_value_t = 200_000)]
        steps: usize,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
    /// SAC behaviour-learner update time at a profile's Point-Robot config (default: paper,
    /// 1024x2 nets, batch 1024), with the achieved matmul GFLOP/s.
    Sac {
        /// Profiles to measure.
        #[arg(long, default_values_t = ["paper".to_owned(), "fast".to_owned()])]
        profile: Vec<String>,
        /// Timed updates per profile.
        #[arg(long, default_value_t = 20)]
        iters: usize,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
}

/// One env-speed row of `omrl bench env`.
#[derive(Debug, Clone, Serialize)]
pub struct EnvSpeedRow {
    /// `family` or `family/backend`.
    pub label: String,
    /// Env steps taken.
    pub steps: usize,
    /// Env steps per second, resets included.
    pub steps_per_sec: f64,
    /// The gymnasium MuJoCo figure for this family on this machine kind (measured-anchors.md).
    pub gymnasium_mujoco: Option<f64>,
    /// `steps_per_sec / gymnasium_mujoco`.
    pub ratio_to_gymnasium: Option<f64>,
}

/// One SAC-update measurement.
#[derive(Debug, Clone, Serialize)]
pub struct SacSpeed {
    /// Profile name.
    pub profile: String,
    /// Hidden width × depth.
    pub nets: String,
    /// Batch size.
    pub batch: usize,
    /// Mean milliseconds per update.
    pub ms_per_update: f64,
    /// Updates per second.
    pub updates_per_sec: f64,
    /// Achieved matmul GFLOP/s.
    pub gflops: f64,
}

/// Runs an `omrl bench` subcommand.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Env { families, steps, json } => {
            let mut targets: Vec<(String, Box<dyn omrl_sim::TaskFamily>)> =
                vec![("point-robot".to_owned(), omrl_sim::family_by_name("point-robot")?)];
            targets.extend(omrl_sim::locomotion::speed::bench_families());
            if !families.is_empty() {
                targets.retain(|(label, _)| {
                    families.iter().any(|f| label == f || label.starts_with(&format!("{f}/")))
                });
            }
            let rows: Vec<EnvSpeedRow> = targets
                .iter()
                .map(|(label, fam)| {
                    let s = measure_env_speed(label, fam.as_ref(), 0, steps, 0);
                    let anchor = mujoco_anchor(fam.name());
                    EnvSpeedRow {
                        label: s.label,
                        steps: s.steps,
                        steps_per_sec: s.steps_per_sec,
                        gymnasium_mujoco: anchor,
                        ratio_to_gymnasium: anchor.map(|a| s.steps_per_sec / a),
                    }
                })
                .collect();
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                println!(
                    "| family/backend | steps | env steps/s | gymnasium MuJoCo (anchor) | ratio |\n|---|---|---|---|---|"
                );
                for r in &rows {
                    let anchor = r.gymnasium_mujoco.map_or("—".to_owned(), |a| format!("{a:.0}"));
                    let ratio = r.ratio_to_gymnasium.map_or("—".to_owned(), |x| format!("{x:.2}×"));
                    println!("| {} | {} | {:.0} | {anchor} | {ratio} |", r.label, r.steps, r.steps_per_sec);
                }
            }
            Ok(())
        }
        BenchCommand::Sac { profile, iters, json } => {
            let mut rows = Vec::new();
            for name in &profile {
                let cfg = crate::profile::Profile::load(name)?.collect.point.sac;
                let b = omrl_agents::sac::bench_update(&cfg, 2, 2, iters);
                let secs = b.per_update.as_secs_f64();
                rows.push(SacSpeed {
                    profile: name.clone(),
                    nets: format!("{}x{}", cfg.hidden_dim, cfg.hidden_depth),
                    batch: cfg.batch_size,
                    ms_per_update: secs * 1e3,
                    updates_per_sec: 1.0 / secs,
                    gflops: b.gflops(),
                });
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                println!(
                    "| profile | nets | batch | ms/update | updates/s | matmul GFLOP/s |\n|---|---|---|---|---|---|"
                );
                for r in &rows {
                    println!(
                        "| {} | {} | {} | {:.1} | {:.1} | {:.0} |",
                        r.profile, r.nets, r.batch, r.ms_per_update, r.updates_per_sec, r.gflops
                    );
                }
            }
            Ok(())
        }
    }
}
