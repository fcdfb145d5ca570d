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
        #[arg(long, default_value_t = 200_000, value_parser = super::steps_flag)]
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
        #[arg(long, default_value_t = 20, value_parser = super::steps_flag)]
        iters: usize,
        /// Also repeat `--iters` updates untimed and write, per profile, the networks before and
        /// after, every update's minibatch and noise, and what it logged into `DIR/sac-<profile>/`
        /// (raw little-endian f32 files and `trace.json`), so another implementation can check it
        /// computes the same numbers (benchmark/compare/vs_pytorch.py does).
        #[arg(long, value_name = "DIR")]
        out: Option<std::path::PathBuf>,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
    /// CSRO training-step time at a profile's meta-training config on synthetic data of each
    /// family's dimensions (default: the paper's point-robot and cheetah-vel configs), with the
    /// peak resident memory of each measurement.
    Csro {
        /// Families to measure.
        #[arg(long = "env", default_values_t = ["point-robot".to_owned(), "cheetah-vel".to_owned()])]
        families: Vec<String>,
        /// Profile whose meta-training config is timed.
        #[arg(long, default_value = "paper")]
        profile: String,
        /// Timed steps per family (after 2 warm-up steps).
        #[arg(long, default_value_t = 10, value_parser = super::steps_flag)]
        steps: usize,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
    /// One Adam training step of a ReLU MLP on an MSE loss (docs/anchors.md §Dense layers):
    /// workload A (40→256×3→1 at batch 4096) and B (27→200×3→20 at batch 16384).
    Mlp {
        /// Timed steps per workload (after 2 warm-up steps).
        #[arg(long, default_value_t = 10, value_parser = super::steps_flag)]
        steps: usize,
        /// Also repeat `--steps` steps untimed and write, per workload, the batch, the target, the
        /// weights before and after, and every step's loss into `DIR/mlp-<workload>/` (raw
        /// little-endian f32 files and `trace.json`), so another implementation can check it
        /// computes the same numbers (benchmark/compare/vs_pytorch.py does).
        #[arg(long, value_name = "DIR")]
        out: Option<std::path::PathBuf>,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
    /// Meta-test env steps: the online protocol with CSRO's untrained policy at a profile's
    /// network sizes on a family's task 0 (policy forward, env step, posterior updates).
    Eval {
        /// Families to measure.
        #[arg(long = "env", default_values_t = ["point-robot".to_owned()])]
        families: Vec<String>,
        /// Profile whose network sizes and protocol budget are used.
        #[arg(long, default_value = "paper")]
        profile: String,
        /// Timed protocol runs per family (after one warm-up run).
        #[arg(long, default_value_t = 5, value_parser = super::steps_flag)]
        runs: usize,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
}

/// Point-Robot's observation and action widths, at which `omrl bench sac` times and traces updates.
pub(super) const SAC_DIMS: (usize, usize) = (2, 2);

/// The dense-layer workloads of `omrl bench mlp`: name, widths, batch.
pub const MLP_WORKLOADS: [(&str, &[usize], usize); 2] =
    [("A", &[40, 256, 256, 256, 1], 4096), ("B", &[27, 200, 200, 200, 20], 16384)];

/// One MLP-step measurement of `omrl bench mlp`.
#[derive(Debug, Clone, Serialize)]
pub struct MlpSpeed {
    /// Workload name (`A`, `B`).
    pub workload: String,
    /// Widths and batch.
    pub shape: String,
    /// Mean milliseconds per step.
    pub ms_per_step: f64,
    /// Fastest step, milliseconds.
    pub min_ms_per_step: f64,
    /// Achieved matmul GFLOP/s at the mean.
    pub gflops: f64,
    /// Peak resident memory during the measurement, MiB (Linux; `None` elsewhere).
    pub peak_rss_mib: Option<f64>,
}

/// One evaluation measurement of `omrl bench eval`.
#[derive(Debug, Clone, Serialize)]
pub struct EvalSpeed {
    /// Family.
    pub family: String,
    /// Profile.
    pub profile: String,
    /// Env steps timed.
    pub env_steps: usize,
    /// Mean microseconds per env step.
    pub us_per_step: f64,
    /// Peak resident memory during the measurement, MiB (Linux; `None` elsewhere).
    pub peak_rss_mib: Option<f64>,
}

/// Prints `rows` as JSON, or as a Markdown table of `header` and each row's cells.
fn print_rows<T: Serialize>(
    rows: &[T],
    json: bool,
    header: &[&str],
    cells: impl Fn(&T) -> Vec<String>,
) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(rows)?);
    } else {
        println!("| {} |\n|{}", header.join(" | "), "---|".repeat(header.len()));
        for r in rows {
            println!("| {} |", cells(r).join(" | "));
        }
    }
    Ok(())
}

/// One CSRO-step measurement of `omrl bench csro`.
#[derive(Debug, Clone, Serialize)]
pub struct CsroSpeed {
    /// Family.
    pub family: String,
    /// Profile.
    pub profile: String,
    /// `T×B, N, BRAC on/off`.
    pub shape: String,
    /// Mean seconds per training step.
    pub s_per_step: f64,
    /// Fastest step.
    pub min_s_per_step: f64,
    /// Peak resident memory during the measurement, MiB (Linux; `None` elsewhere).
    pub peak_rss_mib: Option<f64>,
    /// Matmul GFLOP per step (`csro_step_flops`).
    pub gflop_per_step: f64,
    /// Achieved matmul GFLOP/s.
    pub gflops: f64,
}

/// Resets the kernel's peak-RSS counter of this process (Linux `clear_refs` 5).
fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// This process's peak resident memory since the last reset, MiB.
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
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
    /// The gymnasium MuJoCo figure for this family on this machine kind (docs/anchors.md §MuJoCo).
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
    /// Peak resident memory during the measurement, MiB (Linux; `None` elsewhere).
    pub peak_rss_mib: Option<f64>,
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
        BenchCommand::Csro { families, profile, steps, json } => {
            let p = crate::profile::Profile::load(&profile)?;
            let mut rows = Vec::new();
            for name in &families {
                let family = omrl_sim::family_by_name(name)?;
                let csro = &omrl_agents::methods::csro::SPEC;
                let cfg = csro.configured(&p.meta_config(name)?)?;
                let use_club = cfg.section::<omrl_agents::methods::csro::CsroConfig>().use_club;
                let layout = omrl_agents::backbone::ContextLayout {
                    obs_dim: family.obs_dim(),
                    action_dim: family.action_dim(),
                    with_next_obs: cfg.use_next_obs_in_context,
                };
                let train = omrl_agents::backbone::bench::synthetic_buffers(&layout, 30, 20_000, 0);
                reset_peak_rss();
                let flops = omrl_agents::backbone::bench::csro_step_flops(&cfg, &layout, use_club);
                let b = omrl_agents::backbone::bench::bench_steps(csro, &cfg, layout, &train, 2, steps);
                rows.push(CsroSpeed {
                    family: name.clone(),
                    profile: profile.clone(),
                    shape: format!(
                        "T {} × B {}, N {}, BRAC {}",
                        cfg.meta_batch,
                        cfg.batch_size,
                        cfg.embedding_batch_size,
                        if cfg.brac.use_brac { "on" } else { "off" }
                    ),
                    s_per_step: b.mean_s,
                    min_s_per_step: b.min_s,
                    peak_rss_mib: peak_rss_mib(),
                    gflop_per_step: flops / 1e9,
                    gflops: flops / 1e9 / b.mean_s,
                });
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                println!(
                    "| family | profile | shape | s/step | fastest | steps/s | GFLOP/step | GFLOP/s | peak RSS (MiB) |"
                );
                println!("|---|---|---|---|---|---|---|---|---|");
                for r in &rows {
                    let rss = r.peak_rss_mib.map_or("—".to_owned(), |m| format!("{m:.0}"));
                    println!(
                        "| {} | {} | {} | {:.3} | {:.3} | {:.2} | {:.1} | {:.0} | {rss} |",
                        r.family,
                        r.profile,
                        r.shape,
                        r.s_per_step,
                        r.min_s_per_step,
                        1.0 / r.s_per_step,
                        r.gflop_per_step,
                        r.gflops
                    );
                }
            }
            Ok(())
        }
        BenchCommand::Mlp { steps, json, out } => {
            if let Some(dir) = &out {
                for (name, widths, batch) in MLP_WORKLOADS {
                    super::bench_trace::write_mlp_trace(
                        &dir.join(format!("mlp-{name}")),
                        name,
                        widths,
                        batch,
                        steps,
                    )?;
                }
            }
            let rows: Vec<MlpSpeed> = MLP_WORKLOADS
                .iter()
                .map(|(name, widths, batch)| {
                    reset_peak_rss();
                    let b = omrl_agents::nn::bench::bench_mlp_step(widths, *batch, steps);
                    MlpSpeed {
                        workload: (*name).to_owned(),
                        shape: format!("{widths:?} @ {batch}"),
                        ms_per_step: b.mean_s * 1e3,
                        min_ms_per_step: b.min_s * 1e3,
                        gflops: b.flops / b.mean_s / 1e9,
                        peak_rss_mib: peak_rss_mib(),
                    }
                })
                .collect();
            print_rows(
                &rows,
                json,
                &["workload", "widths @ batch", "ms/step", "fastest ms", "GFLOP/s"],
                |r| {
                    vec![
                        r.workload.clone(),
                        r.shape.clone(),
                        format!("{:.2}", r.ms_per_step),
                        format!("{:.2}", r.min_ms_per_step),
                        format!("{:.0}", r.gflops),
                    ]
                },
            )
        }
        BenchCommand::Eval { families, profile, runs, json } => {
            let p = crate::profile::Profile::load(&profile)?;
            let mut rows = Vec::new();
            for name in &families {
                let family = omrl_sim::family_by_name(name)?;
                let cfg = omrl_agents::methods::csro::SPEC.configured(&p.meta_config(name)?)?;
                let protocol = p.protocol_config(name)?;
                reset_peak_rss();
                let b =
                    omrl_agents::protocol::bench::bench_eval_steps(family.as_ref(), &cfg, &protocol, runs)?;
                rows.push(EvalSpeed {
                    family: name.clone(),
                    profile: profile.clone(),
                    env_steps: b.env_steps,
                    us_per_step: b.per_step_s * 1e6,
                    peak_rss_mib: peak_rss_mib(),
                });
            }
            print_rows(&rows, json, &["family", "profile", "env steps", "µs/step"], |r| {
                vec![
                    r.family.clone(),
                    r.profile.clone(),
                    r.env_steps.to_string(),
                    format!("{:.1}", r.us_per_step),
                ]
            })
        }
        BenchCommand::Sac { profile, iters, out, json } => {
            let mut rows = Vec::new();
            for name in &profile {
                let cfg = crate::profile::Profile::load(name)?.collect.point.sac;
                if let Some(dir) = &out {
                    super::bench_trace::write_sac_trace(&dir.join(format!("sac-{name}")), &cfg, iters)?;
                }
                reset_peak_rss();
                let (obs_dim, action_dim) = SAC_DIMS;
                let b = omrl_agents::sac::bench_update(&cfg, obs_dim, action_dim, iters);
                let secs = b.per_update.as_secs_f64();
                rows.push(SacSpeed {
                    profile: name.clone(),
                    nets: format!("{}x{}", cfg.hidden_dim, cfg.hidden_depth),
                    batch: cfg.batch_size,
                    ms_per_update: secs * 1e3,
                    updates_per_sec: 1.0 / secs,
                    gflops: b.gflops(),
                    peak_rss_mib: peak_rss_mib(),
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
