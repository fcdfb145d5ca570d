//! The OOD-behaviour protocol (docs/protocols.md §4.8): its context is one stochastic episode of
//! the source's behaviour policy on the test task, z is inferred once, one trajectory is reported;
//! [`evaluate`] runs every source on every task.

use omrl_sim::point_robot::PointRobot;
use omrl_sim::seeding::stream;
use omrl_sim::{Env, TaskFamily};
use rand::RngCore;

use super::testkit::{CountingPolicy, LineEnv};
use super::*;
use crate::sac::{BehaviourActor, SacAgent, SacConfig};

fn source(name: &str, obs_dim: usize, action_dim: usize, seed: u64) -> ContextSource {
    let cfg = SacConfig::ci();
    let agent = SacAgent::new(&cfg, obs_dim, action_dim, &mut stream(seed, &["init"]));
    ContextSource {
        name: name.into(),
        actor: BehaviourActor::new(&cfg, obs_dim, action_dim, &agent.actor_weights()).unwrap(),
    }
}

fn line_cfg() -> ProtocolConfig {
    ProtocolConfig {
        num_steps_per_eval: 400,
        num_exp_traj_eval: 1,
        max_path_length: 200,
        ..ProtocolConfig::reference("cheetah-vel").unwrap()
    }
}

/// The mean reward of one stochastic episode of `actor` on `env`, drawing as the collector does
/// after the prior (which the counting policy draws nothing for): the reset, then the noise.
fn episode_mean_reward(
    actor: &BehaviourActor,
    env: &mut dyn Env,
    rng: &mut dyn RngCore,
    max_len: usize,
) -> (f32, usize) {
    let mut obs = env.reset(rng);
    let (mut sum, mut len) = (0.0f32, 0);
    while len < max_len {
        let step = env.step(&actor.act(&obs, false, rng));
        sum += step.reward as f32;
        len += 1;
        obs = step.obs;
        if step.terminated || step.truncated {
            break;
        }
    }
    (sum / len as f32, len)
}

#[test]
fn the_context_is_one_stochastic_episode_of_the_source_on_the_test_task() {
    let c = OodBehaviourCollector::new(vec![source("a", 1, 1, 1), source("b", 1, 1, 2)]).unwrap();
    for (terminate_at, filtering) in [(None, false), (Some(50), false), (None, true)] {
        let p = if filtering { CountingPolicy::filtering(1, 1) } else { CountingPolicy::new(1, 1) };
        for k in 0..2 {
            let mut env = LineEnv::new(terminate_at);
            let log = c.run(&p, &mut env, None, &line_cfg(), &mut stream(3, &["ood"]), k).unwrap();
            let (mean, len) = episode_mean_reward(
                &c.sources()[k].actor,
                &mut LineEnv::new(terminate_at),
                &mut stream(3, &["ood"]),
                200,
            );
            assert_eq!(log.trajectories.len(), 1, "one reported trajectory");
            let t = &log.trajectories[0];
            assert_eq!(t.context_len, len);
            assert_eq!(
                t.z,
                vec![len as f32, mean],
                "source {k}, terminate {terminate_at:?}, filtering {filtering}"
            );
        }
        let acts = p.acts();
        assert!(acts.iter().all(|a| a.deterministic), "the meta-policy acts only in the reported trajectory");
    }
}

#[test]
fn evaluate_runs_every_source_on_every_task_deterministically() {
    let family = PointRobot::dense();
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let c = OodBehaviourCollector::new((0..3).map(|k| source(&format!("s{k}"), 2, 2, k)).collect()).unwrap();
    assert_eq!(c.runs_per_task(&cfg), 3);
    let p = CountingPolicy::new(2, 2);
    let go = || evaluate(&p, &family, &[2, 6], &c, &|_| None, &cfg, 5).unwrap();
    let r = go();
    assert_eq!(r.protocol, "ood-behaviour");
    assert_eq!(r.tasks.iter().map(|t| t.runs.len()).collect::<Vec<_>>(), vec![3, 3]);
    let zs: Vec<&Vec<f32>> = r.tasks[0].runs.iter().map(|l| &l.trajectories[0].z).collect();
    assert!(zs[0] != zs[1] && zs[1] != zs[2], "each run reads its own source: {zs:?}");
    let mean = r.tasks[0].runs.iter().map(|l| l.trajectories[0].ret).sum::<f64>() / 3.0;
    assert_eq!(r.tasks[0].final_return, mean, "a task's result is the mean over the sources");
    assert_eq!(go(), r);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    assert_eq!(one.install(go), r, "thread count does not matter");
}

#[test]
fn sources_that_do_not_fit_the_env_or_none_at_all_are_errors() {
    assert!(OodBehaviourCollector::new(Vec::new()).unwrap_err().to_string().contains("at least one"));
    let c = OodBehaviourCollector::new(vec![source("wide", 3, 2, 0)]).unwrap();
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let mut env = PointRobot::dense().make_env(0);
    let e =
        c.run(&CountingPolicy::new(2, 2), env.as_mut(), None, &cfg, &mut stream(0, &["t"]), 0).unwrap_err();
    assert!(e.to_string().contains("behaviour policy's observation"), "{e}");
    let e =
        c.run(&CountingPolicy::new(2, 2), env.as_mut(), None, &cfg, &mut stream(0, &["t"]), 1).unwrap_err();
    assert!(e.to_string().contains("run 1"), "{e}");
}
