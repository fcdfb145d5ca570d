//! Library entry points for the CLI's inspection and benchmark commands (issue 5, "Tests and
//! measurements"): family listing, a seeded random-action rollout as rows, and env steps/s.
//!
//! Everything is seeded through [`crate::seeding`] streams, so two calls with the same arguments
//! give the same rows.

use std::time::Instant;

use rand::Rng;

use super::{Backend, Profile, locomotion_families};
use crate::seeding::stream;
use crate::{Env, TaskFamily};

/// One step of a rollout.
#[derive(Debug, Clone, PartialEq)]
pub struct RolloutRow {
    /// Step index from 0.
    pub t: usize,
    /// Observation before the step.
    pub obs: Vec<f64>,
    /// Agent-space action.
    pub action: Vec<f64>,
    /// Reward.
    pub reward: f64,
    /// Ended by the task's rule.
    pub terminated: bool,
    /// Ended by the time limit.
    pub truncated: bool,
}

/// One episode of `family`'s task `task` under uniform random actions in `[-1, 1]^A`, reset and
/// actions drawn from the streams `["rollout", name, task, "reset" | "actions"]` under `seed`;
/// at most `max_steps` steps (the horizon if `None`).
///
/// # Panics
/// If `task >= family.num_tasks()`.
pub fn rollout(family: &dyn TaskFamily, task: usize, seed: u64, max_steps: Option<usize>) -> Vec<RolloutRow> {
    let task_label = task.to_string();
    let labels = |what| ["rollout", family.name(), task_label.as_str(), what];
    let mut env = family.make_env(task);
    let mut actions = stream(seed, &labels("actions"));
    let mut obs = env.reset(&mut stream(seed, &labels("reset")));
    let mut rows = Vec::new();
    for t in 0..max_steps.unwrap_or(env.horizon()) {
        let action: Vec<f64> = (0..env.action_dim()).map(|_| actions.random_range(-1.0..=1.0)).collect();
        let s = env.step(&action);
        let done = s.terminated || s.truncated;
        rows.push(RolloutRow {
            t,
            obs,
            action,
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
        });
        obs = s.obs;
        if done {
            break;
        }
    }
    rows
}

/// Writes rows as CSV: `t,obs_0..,action_0..,reward,terminated,truncated`.
pub fn write_csv(rows: &[RolloutRow], out: &mut dyn std::io::Write) -> std::io::Result<()> {
    let Some(first) = rows.first() else { return Ok(()) };
    let mut header = vec!["t".to_owned()];
    header.extend((0..first.obs.len()).map(|i| format!("obs_{i}")));
    header.extend((0..first.action.len()).map(|i| format!("action_{i}")));
    header.extend(["reward", "terminated", "truncated"].map(str::to_owned));
    writeln!(out, "{}", header.join(","))?;
    for r in rows {
        let mut cells = vec![r.t.to_string()];
        cells.extend(r.obs.iter().chain(&r.action).map(|x| x.to_string()));
        cells.extend([
            r.reward.to_string(),
            u8::from(r.terminated).to_string(),
            u8::from(r.truncated).to_string(),
        ]);
        writeln!(out, "{}", cells.join(","))?;
    }
    Ok(())
}

/// The outcome of [`measure_env_speed`].
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSpeed {
    /// Label, e.g. `cheetah-vel/reference`.
    pub label: String,
    /// Env steps taken.
    pub steps: usize,
    /// Episodes started after a termination or truncation.
    pub resets: usize,
    /// Wall-clock seconds of stepping (resets included).
    pub seconds: f64,
    /// `steps / seconds`.
    pub steps_per_sec: f64,
}

/// Env steps/s of `family` task `task` on one thread: `steps` uniform random actions, resetting
/// on termination or truncation (the gymnasium benchmark's protocol, docs/physics.md §1.3).
pub fn measure_env_speed(
    label: &str,
    family: &dyn TaskFamily,
    task: usize,
    steps: usize,
    seed: u64,
) -> EnvSpeed {
    let mut env: Box<dyn Env> = family.make_env(task);
    let mut rng = stream(seed, &["bench", family.name()]);
    let action_dim = env.action_dim();
    let mut action = vec![0.0; action_dim];
    let start = Instant::now();
    env.reset(&mut rng);
    let mut resets = 0;
    for _ in 0..steps {
        for a in &mut action {
            *a = rng.random_range(-1.0..=1.0);
        }
        let s = env.step(&action);
        if s.terminated || s.truncated {
            env.reset(&mut rng);
            resets += 1;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    EnvSpeed { label: label.to_owned(), steps, resets, seconds, steps_per_sec: steps as f64 / seconds }
}

/// Every locomotion family on both rapier profiles, and on MuJoCo when the `mujoco` feature is
/// on and its venv loads, labelled `name/backend`, for `omrl bench env`.
pub fn bench_families() -> Vec<(String, Box<dyn TaskFamily>)> {
    let rapier = [Backend::Rapier(Profile::Reference), Backend::Rapier(Profile::Fast)];
    let backends = rapier.into_iter().chain(available_mujoco());
    let mut out: Vec<(String, Box<dyn TaskFamily>)> = Vec::new();
    for b in backends {
        for f in locomotion_families(b) {
            out.push((format!("{}/{}", f.name(), b.name()), f));
        }
    }
    out
}

/// MuJoCo, when the `mujoco` feature is on and its venv loads.
fn available_mujoco() -> Option<Backend> {
    #[cfg(feature = "mujoco")]
    if crate::model::mujoco_sim::mujoco_version().is_ok() {
        return Some(Backend::Mujoco);
    }
    None
}

/// The MuJoCo 4.0.1 gymnasium env steps/s per core measured on this machine kind
/// (docs/anchors.md §MuJoCo), by family.
pub fn mujoco_anchor(family: &str) -> Option<f64> {
    match family {
        "cheetah-vel" => Some(26_847.0),
        "hopper-rand-params" => Some(11_045.0),
        "walker-rand-params" => Some(9_547.0),
        "ant-goal" => Some(4_834.0),
        "humanoid-dir" => Some(4_348.0),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::locomotion::RandParams;

    #[test]
    fn rollouts_are_seeded_and_end_at_done() {
        let f = RandParams::hopper();
        let a = rollout(&f, 2, 5, None);
        assert_eq!(a, rollout(&f, 2, 5, None));
        let last = a.last().unwrap();
        assert!(last.terminated || last.truncated);
        assert!(a.len() <= 200);
        let mut csv = Vec::new();
        write_csv(&a, &mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert!(text.starts_with("t,obs_0,"));
        assert_eq!(text.lines().count(), a.len() + 1);
    }

    #[test]
    fn registry_includes_locomotion_with_dt() {
        let c = crate::family_by_name("cheetah-vel").unwrap();
        assert_eq!((c.obs_dim(), c.action_dim(), c.horizon()), (20, 6, 200));
        assert!((c.dt().unwrap() - 0.05).abs() < 1e-12);
        assert_eq!(crate::family_by_name("walker-rand-params").unwrap().obs_dim(), 17);
        assert_eq!(crate::family_by_name("point-robot").unwrap().dt(), None);
    }

    #[test]
    fn speed_measurement_counts_steps() {
        let (label, fam) = bench_families().into_iter().next().unwrap();
        assert_eq!(label, "cheetah-vel/rapier-reference");
        let s = measure_env_speed(&label, fam.as_ref(), 0, 10, 0);
        assert_eq!(s.steps, 10);
        assert!(s.steps_per_sec > 0.0);
        assert_eq!(mujoco_anchor("cheetah-vel"), Some(26_847.0));
    }
}
