//! The numbers behind `omrl bench mlp --out` and `omrl bench sac --out`: a workload's inputs,
//! weights and logged values as raw little-endian `f32` files and a `trace.json`, so another
//! implementation (benchmark/compare/vs_pytorch.py) can repeat the same steps and compare.

use std::path::Path;

use anyhow::Context;
use omrl_agents::nn::LayerWeights;
use omrl_agents::sac::{SacConfig, SacWeights};

/// A trace directory being written; every file is replaced atomically.
struct TraceDir<'a>(&'a Path);

impl<'a> TraceDir<'a> {
    fn create(dir: &'a Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(Self(dir))
    }

    /// `values` as little-endian `f32`s in `file`.
    fn f32s(&self, file: &str, values: &[f32]) -> anyhow::Result<()> {
        let path = self.0.join(file);
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        crate::atomic::write_atomic(&path, &bytes).with_context(|| format!("writing {}", path.display()))
    }

    /// Each layer's weight `[input, output]` and bias as `<prefix>-w<i>.f32` and `<prefix>-b<i>.f32`.
    fn layers(&self, prefix: &str, layers: &[LayerWeights]) -> anyhow::Result<()> {
        for (i, layer) in layers.iter().enumerate() {
            self.f32s(&format!("{prefix}-w{i}.f32"), &layer.weight)?;
            self.f32s(&format!("{prefix}-b{i}.f32"), &layer.bias)?;
        }
        Ok(())
    }

    /// `manifest` as `trace.json`.
    fn manifest(&self, manifest: &serde_json::Value) -> anyhow::Result<()> {
        let path = self.0.join("trace.json");
        crate::atomic::write_atomic(&path, serde_json::to_string_pretty(manifest)?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))
    }
}

/// Writes [`omrl_agents::nn::bench::trace_mlp_steps`] of one workload into `dir`: `x.f32`, `y.f32`,
/// `initial-w<i>.f32`/`initial-b<i>.f32`, `trained-w<i>.f32`/`trained-b<i>.f32` and `trace.json`
/// with the shapes, the Adam settings and the losses.
pub(super) fn write_mlp_trace(
    dir: &Path,
    name: &str,
    widths: &[usize],
    batch: usize,
    steps: usize,
) -> anyhow::Result<()> {
    let trace = omrl_agents::nn::bench::trace_mlp_steps(widths, batch, steps);
    let out = TraceDir::create(dir)?;
    out.f32s("x.f32", &trace.x)?;
    out.f32s("y.f32", &trace.y)?;
    out.layers("initial", &trace.initial)?;
    out.layers("trained", &trace.trained)?;
    out.manifest(&serde_json::json!({
        "workload": name,
        "widths": widths,
        "batch": batch,
        "steps": steps,
        "adam": omrl_agents::nn::bench::MLP_STEP_ADAM,
        "losses": trace.losses,
    }))
}

/// Writes [`omrl_agents::sac::trace_updates`] of `steps` updates of `cfg` into `dir`: the networks
/// before and after (`<initial|trained>-<actor|q1|q2|q1-target|q2-target>-w<i>.f32`/`-b<i>.f32`),
/// every update's minibatch (`obs.f32`, `actions.f32`, `rewards.f32`, `next-obs.f32`,
/// `not-done.f32`, `[steps, B, ·]`) and noise (`target-noise.f32`, `[steps, B, A]`;
/// `actor-noise.f32`, one `[B, A]` per update that stepped the actor), and `trace.json` with the
/// config, `log α`, Adam's ε and each update's logged values.
pub(super) fn write_sac_trace(dir: &Path, cfg: &SacConfig, steps: usize) -> anyhow::Result<()> {
    let (obs_dim, action_dim) = super::bench::SAC_DIMS;
    let trace = omrl_agents::sac::trace_updates(cfg, obs_dim, action_dim, steps);
    let out = TraceDir::create(dir)?;
    for (stage, weights) in [("initial", &trace.initial), ("trained", &trace.trained)] {
        let SacWeights { actor, critics, targets } = weights;
        out.layers(&format!("{stage}-actor"), actor)?;
        for (i, (critic, target)) in critics.iter().zip(targets).enumerate() {
            out.layers(&format!("{stage}-q{}", i + 1), critic)?;
            out.layers(&format!("{stage}-q{}-target", i + 1), target)?;
        }
    }
    let cat = |part: &dyn Fn(&omrl_agents::sac::SacStepTrace) -> Option<&[f32]>| -> Vec<f32> {
        trace.steps.iter().filter_map(part).flatten().copied().collect()
    };
    out.f32s("obs.f32", &cat(&|s| Some(&s.batch.obs)))?;
    out.f32s("actions.f32", &cat(&|s| Some(&s.batch.actions)))?;
    out.f32s("rewards.f32", &cat(&|s| Some(&s.batch.rewards)))?;
    out.f32s("next-obs.f32", &cat(&|s| Some(&s.batch.next_obs)))?;
    out.f32s("not-done.f32", &cat(&|s| Some(&s.batch.not_done_no_max)))?;
    out.f32s("target-noise.f32", &cat(&|s| Some(&s.target_noise)))?;
    out.f32s("actor-noise.f32", &cat(&|s| s.actor_noise.as_deref()))?;
    let logged: Vec<_> = trace
        .steps
        .iter()
        .map(|s| {
            serde_json::json!({
                "actor_updated": s.actor_noise.is_some(),
                "critic_loss": s.stats.critic_loss,
                "actor_loss": s.stats.actor_loss,
                "alpha": s.stats.alpha,
                "entropy": s.stats.entropy,
            })
        })
        .collect();
    out.manifest(&serde_json::json!({
        "obs_dim": obs_dim,
        "action_dim": action_dim,
        "steps": steps,
        "sac": cfg,
        "log_alpha": trace.log_alpha,
        "adam_epsilon": trace.adam_epsilon,
        "updates": logged,
    }))
}
