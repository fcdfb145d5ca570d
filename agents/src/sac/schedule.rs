//! The behaviour-data schedule: one SAC run on one task, with checkpoint trajectories
//! (docs/dataset.md §2.3, pytorch_sac's `train.py` `Workspace.run` as CSRO modified it).

use std::ops::ControlFlow;

use omrl_sim::seeding::stream;
use omrl_sim::{Env, FamilyGroup, Step, TaskFamily, Trajectory};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::agent::SacAgent;
use super::buffer::ReplayBuffer;
use super::config::SacConfig;
use crate::nn::LayerWeights;
use crate::validate::{InvalidValue, MAX_STEPS, Rules, f32_bytes, fits_in_memory};

/// The schedule of one behaviour run (docs/dataset.md §2.3 table). Read from TOML profiles: every field must be
/// given and unknown keys are rejected.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleConfig {
    /// Env steps of the run (point 5,000; MuJoCo 1,000,000). Also the replay capacity.
    pub num_train_steps: usize,
    /// Leading steps with uniform random actions and no updates (point 2,000; MuJoCo 50,000).
    pub num_seed_steps: usize,
    /// Checkpoint period in env steps (point 200; MuJoCo 50,000).
    pub eval_frequency: usize,
    /// Deterministic episodes per checkpoint (point 1; MuJoCo 20).
    pub num_eval_episodes: usize,
    /// Stochastic episodes per checkpoint, the ones meta-training reads (50).
    pub num_eval_sample_episodes: usize,
}

impl ScheduleConfig {
    /// `config/train_point.yaml` (docs/dataset.md §2.3).
    pub fn paper_point() -> Self {
        Self {
            num_train_steps: 5_000,
            num_seed_steps: 2_000,
            eval_frequency: 200,
            num_eval_episodes: 1,
            num_eval_sample_episodes: 50,
        }
    }

    /// `config/train.yaml`, used for every MuJoCo family (docs/dataset.md §2.3).
    pub fn paper_mujoco() -> Self {
        Self {
            num_train_steps: 1_000_000,
            num_seed_steps: 50_000,
            eval_frequency: 50_000,
            num_eval_episodes: 20,
            num_eval_sample_episodes: 50,
        }
    }

    /// Checks every value against its rule (docs/robustness.md §Configs); the error names the
    /// key (`schedule.…`). The first update samples the replay buffer, so at least one seed step
    /// must come first.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let r = Rules::new("schedule");
        r.count("num_train_steps", self.num_train_steps, MAX_STEPS)?;
        r.count("num_seed_steps", self.num_seed_steps, MAX_STEPS)?;
        r.count("eval_frequency", self.eval_frequency, MAX_STEPS)?;
        r.count_or_zero("num_eval_episodes", self.num_eval_episodes, MAX_STEPS)?;
        r.count_or_zero("num_eval_sample_episodes", self.num_eval_sample_episodes, MAX_STEPS)
    }
}

/// Everything a behaviour run needs besides the family, task and seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BehaviourConfig {
    /// The learner.
    pub sac: SacConfig,
    /// The schedule.
    pub schedule: ScheduleConfig,
}

impl BehaviourConfig {
    /// Checks both parts' values and that a run on a family with these dimensions fits in
    /// `memory` bytes (the learner and its replay buffer of `num_train_steps` transitions).
    pub fn validate_for(
        &self,
        obs_dim: usize,
        action_dim: usize,
        memory: Option<u64>,
    ) -> Result<(), InvalidValue> {
        self.sac.validate()?;
        self.schedule.validate()?;
        let replay = f32_bytes(&[self.schedule.num_train_steps, 2 * obs_dim + action_dim + 3]);
        let bytes = self.sac.memory_bytes(obs_dim, action_dim).saturating_add(replay);
        fits_in_memory("sac.hidden_dim, sac.batch_size, schedule.num_train_steps", bytes, memory)
    }

    /// The reference config for `family`: [`SacConfig::paper`] with the schedule of the family's
    /// group ([`omrl_sim::FamilyReference::group`]: `train_point.yaml` for Point-Robot and its
    /// variants, `train.yaml` for the MuJoCo families).
    pub fn paper(family: &dyn TaskFamily) -> Self {
        let schedule = match family.reference().group {
            FamilyGroup::Point => ScheduleConfig::paper_point(),
            FamilyGroup::Locomotion => ScheduleConfig::paper_mujoco(),
        };
        Self { sac: SacConfig::paper(), schedule }
    }
}

/// The checkpoint rule of docs/dataset.md §2.3, checked only at episode boundaries: fires when
/// `step > num_seed_steps` and `step / eval_frequency > eval_times`, then sets
/// `eval_times = step / eval_frequency` and labels the checkpoint `eval_times · eval_frequency`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckpointTrigger {
    num_seed_steps: usize,
    eval_frequency: usize,
    eval_times: usize,
}

impl CheckpointTrigger {
    /// A trigger that has not fired yet.
    pub fn new(schedule: &ScheduleConfig) -> Self {
        Self {
            num_seed_steps: schedule.num_seed_steps,
            eval_frequency: schedule.eval_frequency,
            eval_times: 0,
        }
    }

    /// At an episode boundary after `step` env steps: the checkpoint label, if one fires.
    pub fn at_episode_boundary(&mut self, step: usize) -> Option<usize> {
        let times = step / self.eval_frequency;
        (step > self.num_seed_steps && times > self.eval_times).then(|| {
            self.eval_times = times;
            times * self.eval_frequency
        })
    }
}

/// The episodes dumped at one checkpoint (docs/dataset.md §2.3 (a), (b)).
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The label `N` the reference names its files by (`trj_evalsample{e}_step{N}.npy`).
    pub label: usize,
    /// The env step at which it was taken (≥ label; e.g. 2020 for label 2000).
    pub step: usize,
    /// `num_eval_episodes` episodes with the deterministic action `tanh(μ)`.
    pub deterministic: Vec<Trajectory>,
    /// `num_eval_sample_episodes` episodes with sampled actions.
    pub stochastic: Vec<Trajectory>,
    /// The actor's weights at the checkpoint (docs/dataset.md §2.3 (c)), taken before its
    /// episodes; they act as the episodes' policy did.
    pub actor: Vec<LayerWeights>,
}

impl Checkpoint {
    /// Mean return of the stochastic episodes (NaN if there are none).
    pub fn mean_stochastic_return(&self) -> f64 {
        mean_return(&self.stochastic)
    }

    /// Mean return of the deterministic episodes (NaN if there are none).
    pub fn mean_deterministic_return(&self) -> f64 {
        mean_return(&self.deterministic)
    }
}

fn mean_return(trajectories: &[Trajectory]) -> f64 {
    trajectories.iter().map(Trajectory::total_return).sum::<f64>() / trajectories.len() as f64
}

/// The result of [`train_behaviour`]: its checkpoints in order.
#[derive(Debug, Clone, PartialEq)]
pub struct BehaviourRun {
    /// One entry per checkpoint, by increasing label.
    pub checkpoints: Vec<Checkpoint>,
}

/// Where a behaviour run stands, reported at every episode boundary and at the end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BehaviourProgress {
    /// Env steps done.
    pub steps_done: usize,
    /// Env steps of the whole run.
    pub steps_total: usize,
    /// Checkpoints taken so far.
    pub checkpoints: usize,
    /// Mean stochastic return of the latest checkpoint, once there is one.
    pub last_mean_stochastic_return: Option<f64>,
}

/// Trains SAC on `task` of `family` for `cfg.schedule.num_train_steps` env steps and returns the
/// checkpoint trajectories (docs/dataset.md §2.3), as a pure function of its arguments; or `None`
/// when `progress`, called at every episode boundary, breaks (a signal stopped the collection:
/// docs/robustness.md §Interruption).
///
/// Per env step: choose the action (uniform in `[−1, 1]^A` during the first `num_seed_steps`
/// steps, else a stochastic policy sample clamped to `[−1, 1]`), then one [`SacAgent::update`]
/// once `step ≥ num_seed_steps`, then the env step. At each episode boundary the
/// [`CheckpointTrigger`] is consulted; a checkpoint runs its episodes to `done` on a separate env
/// of the same task.
///
/// For sparse families SAC trains on the dense reward (`Step::dense_reward`), as FOCAL/IDAQ's
/// data collection does (docs/methods.md §7); trajectories record both rewards.
///
/// Random streams, all under `seed` and labelled `behaviour/<family>/<task>/…`: `init`
/// (weights), `explore` (seed-phase actions, training-action noise), `update` (minibatches,
/// update noise), `eval` (checkpoint action noise), `env` and `eval-env` (env resets).
///
/// # Panics
/// If `cfg` fails validation or `task` is out of range.
pub fn train_behaviour(
    family: &dyn TaskFamily,
    task: usize,
    cfg: &BehaviourConfig,
    seed: u64,
    progress: &mut dyn FnMut(&BehaviourProgress) -> ControlFlow<()>,
) -> Option<BehaviourRun> {
    if let Err(e) = cfg.schedule.validate() {
        panic!("invalid behaviour schedule: {e}");
    }
    let task_label = task.to_string();
    let rng = |name: &str| stream(seed, &["behaviour", family.name(), &task_label, name]);
    let (mut explore_rng, mut update_rng, mut eval_rng) = (rng("explore"), rng("update"), rng("eval"));
    let (mut env_rng, mut eval_env_rng) = (rng("env"), rng("eval-env"));
    let (obs_dim, action_dim) = (family.obs_dim(), family.action_dim());
    let schedule = &cfg.schedule;

    let mut agent = SacAgent::new(&cfg.sac, obs_dim, action_dim, &mut rng("init"));
    let mut buffer = ReplayBuffer::new(obs_dim, action_dim, schedule.num_train_steps);
    let mut trigger = CheckpointTrigger::new(schedule);
    let mut env = family.make_env(task);
    let mut checkpoints: Vec<Checkpoint> = Vec::new();
    let mut obs = Vec::new();
    let mut done = true;
    let mut report = |steps_done: usize, checkpoints: &[Checkpoint]| {
        progress(&BehaviourProgress {
            steps_done,
            steps_total: schedule.num_train_steps,
            checkpoints: checkpoints.len(),
            last_mean_stochastic_return: checkpoints.last().map(Checkpoint::mean_stochastic_return),
        })
    };

    for step in 0..schedule.num_train_steps {
        if done {
            if let Some(label) = trigger.at_episode_boundary(step) {
                let eval = |deterministic, n, rng: &mut _, env_rng: &mut _| {
                    run_episodes(&agent, family, task, n, deterministic, rng, env_rng)
                };
                checkpoints.push(Checkpoint {
                    label,
                    step,
                    actor: agent.actor_weights(),
                    deterministic: eval(true, schedule.num_eval_episodes, &mut eval_rng, &mut eval_env_rng),
                    stochastic: eval(
                        false,
                        schedule.num_eval_sample_episodes,
                        &mut eval_rng,
                        &mut eval_env_rng,
                    ),
                });
            }
            if report(step, &checkpoints).is_break() {
                return None;
            }
            obs = env.reset(&mut env_rng);
        }
        let action: Vec<f64> = if step < schedule.num_seed_steps {
            (0..action_dim).map(|_| explore_rng.random_range(-1.0..=1.0)).collect()
        } else {
            agent.act(&obs, false, &mut explore_rng)
        };
        if step >= schedule.num_seed_steps {
            agent.update(&buffer, &mut update_rng);
        }
        let s = env.step(&action);
        buffer.push(&obs, &action, critic_reward(&s), &s.obs, s.terminated, s.truncated);
        done = s.terminated || s.truncated;
        obs = s.obs;
    }
    report(schedule.num_train_steps, &checkpoints).is_continue().then_some(BehaviourRun { checkpoints })
}

/// The reward SAC trains on: the dense one where the family's reported reward is sparse.
fn critic_reward(step: &Step) -> f64 {
    step.dense_reward.unwrap_or(step.reward)
}

/// `n` episodes of `task`, each run until the env reports an end, stepped in lockstep so that
/// every step is one batched policy forward. Action noise is drawn episode by episode in index
/// order among the episodes still running.
fn run_episodes(
    agent: &SacAgent,
    family: &dyn TaskFamily,
    task: usize,
    n: usize,
    deterministic: bool,
    rng: &mut impl Rng,
    env_rng: &mut impl Rng,
) -> Vec<Trajectory> {
    let proto = family.make_env(task);
    let mut envs: Vec<Box<dyn Env>> = (0..n).map(|_| proto.clone()).collect();
    let mut obs: Vec<Vec<f64>> = envs.iter_mut().map(|e| e.reset(env_rng)).collect();
    let mut trajectories = vec![Trajectory::default(); n];
    let mut running: Vec<usize> = (0..n).collect();
    let a = family.action_dim();
    while !running.is_empty() {
        let batch: Vec<f64> = running.iter().flat_map(|&i| obs[i].iter().copied()).collect();
        let actions = agent.act_batch(&batch, deterministic, rng);
        let mut still = Vec::with_capacity(running.len());
        for (row, &i) in running.iter().enumerate() {
            let action = &actions[row * a..(row + 1) * a];
            let s = envs[i].step(action);
            trajectories[i].push(&obs[i], action, &s);
            if !(s.terminated || s.truncated) {
                still.push(i);
            }
            obs[i] = s.obs;
        }
        running = still;
    }
    trajectories
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels_with_episode_length(schedule: &ScheduleConfig, horizon: usize) -> Vec<(usize, usize)> {
        let mut trigger = CheckpointTrigger::new(schedule);
        (0..schedule.num_train_steps)
            .step_by(horizon)
            .filter_map(|step| trigger.at_episode_boundary(step).map(|label| (label, step)))
            .collect()
    }

    #[test]
    fn point_labels_are_2000_to_4800_and_the_first_fires_at_2020() {
        let fired = labels_with_episode_length(&ScheduleConfig::paper_point(), 20);
        let labels: Vec<usize> = fired.iter().map(|f| f.0).collect();
        assert_eq!(labels, (2000..=4800).step_by(200).collect::<Vec<_>>());
        assert_eq!(fired[0], (2000, 2020));
        assert!(fired[1..].iter().all(|&(label, step)| label == step));
    }

    #[test]
    fn mujoco_labels_are_50k_to_950k() {
        let fired = labels_with_episode_length(&ScheduleConfig::paper_mujoco(), 200);
        let labels: Vec<usize> = fired.iter().map(|f| f.0).collect();
        assert_eq!(labels, (50_000..=950_000).step_by(50_000).collect::<Vec<_>>());
        assert_eq!(fired[0], (50_000, 50_200));
    }

    #[test]
    fn sparse_steps_train_on_the_dense_reward() {
        let step = |dense| Step {
            obs: vec![],
            reward: 0.5,
            dense_reward: dense,
            terminated: false,
            truncated: false,
        };
        assert_eq!(critic_reward(&step(Some(-0.3))), -0.3);
        assert_eq!(critic_reward(&step(None)), 0.5);
    }

    #[test]
    fn reads_a_behaviour_config_from_toml() {
        let text = r#"
            [sac]
            hidden_dim = 256
            hidden_depth = 2
            batch_size = 256
            discount = 0.99
            init_temperature = 0.1
            actor_lr = 1e-4
            critic_lr = 1e-4
            alpha_lr = 1e-4
            adam_betas = [0.9, 0.999]
            critic_tau = 0.005
            critic_target_update_frequency = 2
            actor_update_frequency = 1
            log_std_bounds = [-5.0, 2.0]

            [schedule]
            num_train_steps = 5000
            num_seed_steps = 2000
            eval_frequency = 200
            num_eval_episodes = 1
            num_eval_sample_episodes = 50
        "#;
        let cfg: BehaviourConfig = toml::from_str(text).unwrap();
        assert_eq!(cfg, BehaviourConfig { sac: SacConfig::fast(), schedule: ScheduleConfig::paper_point() });
        assert!(toml::from_str::<BehaviourConfig>(&format!("{text}\nextra = 1")).is_err());
    }
}
