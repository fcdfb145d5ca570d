//! `omrl bench …`: speed measurements, printed as Markdown (or JSON). Timings live here, never in
//! tests; ratios are taken against a baseline measured in the same process.

use std::time::Instant;

use clap::Subcommand;
use rand::Rng;
use serde::Serialize;

/// `omrl bench` subcommands.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Env steps per second under uniform random actions, per family (one core).
    Env {
        /// Families to measure (default: all).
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

/// One env-speed measurement.
#[derive(Debug, Clone, Serialize)]
pub struct EnvSpeed {
    /// Family name.
    pub family: String,
    /// Env steps taken.
    pub steps: usize,
    /// Steps per second (resets included).
    pub steps_per_sec: f64,
}

/// Steps task 0 of `family` for `steps` steps with seeded uniform random actions, resetting at
/// episode ends, and returns the rate.
pub fn env_speed(family: &str, steps: usize) -> anyhow::Result<EnvSpeed> {
    let f = omrl_sim::family_by_name(family)?;
    let mut env = f.make_env(0);
    let mut rng = omrl_sim::seeding::stream(0, &["bench", "env", family]);
    let mut action = vec![0.0; f.action_dim()];
    env.reset(&mut rng);
    let start = Instant::now();
    for _ in 0..steps {
        action.iter_mut().for_each(|a| *a = rng.random_range(-1.0..=1.0));
        let s = env.step(&action);
        if s.terminated || s.truncated {
            env.reset(&mut rng);
        }
    }
    let secs = start.elapsed().as_secs_f64();
    Ok(EnvSpeed { family: family.to_owned(), steps, steps_per_sec: steps as f64 / secs })
}

/// Runs an `omrl bench` subcommand.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Env { families, steps, json } => {
            let names = if families.is_empty() {
                omrl_sim::families().iter().map(|f| f.name().to_owned()).collect()
            } else {
                families
            };
            let rows = names.iter().map(|n| env_speed(n, steps)).collect::<anyhow::Result<Vec<_>>>()?;
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                println!("| family | steps | env steps/s |\n|---|---|---|");
                for r in &rows {
                    println!("| {} | {} | {:.0} |", r.family, r.steps, r.steps_per_sec);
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
