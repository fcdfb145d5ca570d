//! Schedules of the three protocols (docs/protocols.md §4.2–§4.4, "Resulting schedule"),
//! determinism of [`evaluate`] and the aggregation of §4.5.

use std::collections::BTreeMap;

use omrl_sim::point_robot::PointRobot;
use omrl_sim::seeding::stream;
use omrl_sim::{Env, TaskFamily};
use serde::Deserialize;

use super::testkit::{ActCall, CountingPolicy, LineEnv, offline_buffer};
use super::*;
use crate::backbone::TaskBuffer;

fn run(
    c: &dyn ContextCollector,
    p: &CountingPolicy,
    env: &mut dyn Env,
    offline: Option<&TaskBuffer>,
    family: &str,
) -> EpisodeLog {
    run_with(c, p, env, offline, &ProtocolConfig::reference(family).unwrap())
}

fn run_with(
    c: &dyn ContextCollector,
    p: &CountingPolicy,
    env: &mut dyn Env,
    offline: Option<&TaskBuffer>,
    cfg: &ProtocolConfig,
) -> EpisodeLog {
    c.run(p, env, offline, cfg, &mut stream(0, &["test"]), 0).unwrap()
}

/// An 800-step budget on the locomotion horizon (Ant-Goal's, docs/protocols.md §4.1).
fn long_budget() -> ProtocolConfig {
    ProtocolConfig { num_steps_per_eval: 800, ..ProtocolConfig::reference("cheetah-vel").unwrap() }
}

fn point_env() -> Box<dyn Env> {
    PointRobot::dense().make_env(2)
}

fn z_contexts(log: &EpisodeLog) -> Vec<Option<usize>> {
    log.trajectories.iter().map(|t| t.z_context).collect()
}

fn context_lens(log: &EpisodeLog) -> Vec<usize> {
    log.trajectories.iter().map(|t| t.context_len).collect()
}

/// Per iteration: the exploration episodes' (len, random steps, z rows).
fn explorations(log: &EpisodeLog) -> Vec<Vec<(usize, usize, Option<usize>)>> {
    let e =
        |t: &TrajectoryRecord| t.exploration.iter().map(|e| (e.len, e.random_steps, e.z_context)).collect();
    log.trajectories.iter().map(e).collect()
}

/// The z rows of the calls with the given determinism, run-length encoded as (z rows, calls).
fn act_runs(acts: &[ActCall], deterministic: bool) -> Vec<(f32, usize)> {
    let mut runs: Vec<(f32, usize)> = Vec::new();
    for a in acts.iter().filter(|a| a.deterministic == deterministic) {
        match runs.last_mut() {
            Some((z, n)) if *z == a.z_rows => *n += 1,
            _ => runs.push((a.z_rows, 1)),
        }
    }
    runs
}

#[test]
fn np_point_schedule() {
    let p = CountingPolicy::new(2, 2);
    let log = run(&NpCollector, &p, point_env().as_mut(), None, "point-robot");
    assert_eq!(log.trajectories.len(), 20);
    for (k, t) in log.trajectories.iter().enumerate() {
        assert_eq!(t.len, 20);
        let z = (k > 0).then_some(20 * k);
        assert_eq!(t.z_context, z, "eval {} uses z from the {k} previous explorations", k + 1);
        assert_eq!(t.context_len, 20 * (k + 1), "only explorations are in the context");
        let random = if k < 10 { 20 } else { 0 };
        assert_eq!(explorations(&log)[k], vec![(20, random, z)], "exploration {}", k + 1);
    }
    assert_eq!(log.trajectories[19].z_context, Some(380), "the reported eval: 200 random + 180 policy");
    assert_eq!(p.infers(), (1..=20).map(|k| 20 * k).collect::<Vec<_>>());
    let stochastic: Vec<(f32, usize)> = (10..20).map(|k| (20.0 * k as f32, 20)).collect();
    assert_eq!(act_runs(&p.acts(), false), stochastic, "explorations 11-20 run the stochastic policy");
    let deterministic: Vec<(f32, usize)> = (0..20).map(|k| (20.0 * k as f32, 20)).collect();
    assert_eq!(act_runs(&p.acts(), true), deterministic);
}

#[test]
fn np_600_step_schedule() {
    let p = CountingPolicy::new(1, 1);
    let log = run(&NpCollector, &p, &mut LineEnv::new(None), None, "cheetah-vel");
    assert_eq!(z_contexts(&log), vec![None, None, Some(400)]);
    assert_eq!(context_lens(&log), vec![200, 400, 600]);
    let expected = vec![vec![(200, 200, None)], vec![(200, 100, None)], vec![(200, 0, Some(400))]];
    assert_eq!(explorations(&log), expected, "200 random; 100 random + 100 policy with the prior");
    assert_eq!(act_runs(&p.acts(), false), vec![(0.0, 100), (400.0, 200)]);
    assert_eq!(act_runs(&p.acts(), true), vec![(0.0, 400), (400.0, 200)]);
}

#[test]
fn np_800_step_schedule() {
    let p = CountingPolicy::new(1, 1);
    let log = run_with(&NpCollector, &p, &mut LineEnv::new(None), None, &long_budget());
    assert_eq!(z_contexts(&log), vec![None, None, Some(400), Some(600)]);
    let expected = vec![
        vec![(200, 200, None)],
        vec![(200, 200, None)],
        vec![(200, 0, Some(400))],
        vec![(200, 0, Some(600))],
    ];
    assert_eq!(explorations(&log), expected, "eval 4 uses 400 random + 200 policy transitions");
}

#[test]
fn np_with_early_termination_applies_the_rules_literally() {
    // Episodes end after 150 steps: each exploration phase takes two episodes (300 ≥ 200), the
    // step counter advances by the 150-step evaluations, and z is first inferred after the
    // third evaluation (450 ≥ 400), from the 900 exploration rows.
    let p = CountingPolicy::new(1, 1);
    let log = run(&NpCollector, &p, &mut LineEnv::new(Some(150)), None, "cheetah-vel");
    assert!(log.trajectories.iter().all(|t| t.len == 150));
    assert_eq!(z_contexts(&log), vec![None, None, None, Some(900)]);
    assert_eq!(context_lens(&log), vec![300, 600, 900, 1200]);
    let random: Vec<Vec<usize>> =
        log.trajectories.iter().map(|t| t.exploration.iter().map(|e| e.random_steps).collect()).collect();
    assert_eq!(random, vec![vec![150, 150], vec![150, 150], vec![0, 0], vec![0, 0]]);
}

#[test]
fn online_schedules() {
    let p = CountingPolicy::new(2, 2);
    let log = run(&OnlineCollector, &p, point_env().as_mut(), None, "point-robot");
    assert_eq!(log.trajectories.len(), 20);
    assert_eq!(z_contexts(&log), (0..20).map(|k| (k > 0).then_some(20 * k)).collect::<Vec<_>>());
    assert_eq!(context_lens(&log), (0..20).map(|k| 20 * k).collect::<Vec<_>>(), "reported = context");
    assert!(log.trajectories.iter().all(|t| t.exploration.is_empty()));
    assert!(p.acts().iter().all(|a| a.deterministic));

    let log = run(&OnlineCollector, &CountingPolicy::new(1, 1), &mut LineEnv::new(None), None, "cheetah-vel");
    assert_eq!(z_contexts(&log), vec![None, None, Some(400)]);
    let log =
        run_with(&OnlineCollector, &CountingPolicy::new(1, 1), &mut LineEnv::new(None), None, &long_budget());
    assert_eq!(z_contexts(&log), vec![None, None, Some(400), Some(600)]);
    assert_eq!(context_lens(&log), vec![0, 200, 400, 600]);
}

#[test]
fn a_sampled_z_is_redrawn_after_every_trajectory() {
    // Online, 600-step budget: two prior trajectories, then posteriors. A sampling policy's two
    // prior z's are separate draws; the deterministic policy's are the same zeros.
    let sampled = CountingPolicy::sampling(1, 1);
    let log = run(&OnlineCollector, &sampled, &mut LineEnv::new(None), None, "cheetah-vel");
    let (z0, z1) = (&log.trajectories[0].z, &log.trajectories[1].z);
    assert!(z0[0] == 0.0 && z1[0] == 0.0 && z0[1] != z1[1], "{z0:?} {z1:?}");
    assert_eq!(z_contexts(&log), vec![None, None, Some(400)]);
    assert_eq!(sampled.infers(), vec![400, 600], "a prior redraw infers nothing");
    let log = run(&OnlineCollector, &CountingPolicy::new(1, 1), &mut LineEnv::new(None), None, "cheetah-vel");
    assert_eq!(log.trajectories[0].z, log.trajectories[1].z);

    // Np on Point-Robot: one 20-step exploration trajectory per iteration. After it, a sampled z
    // is redrawn from the posterior of the rows it was inferred from, so every iteration after
    // the first infers twice: the redraw (previous rows) and the update (the new rows).
    let sampled = CountingPolicy::sampling(2, 2);
    run(&NpCollector, &sampled, point_env().as_mut(), None, "point-robot");
    let deterministic = CountingPolicy::new(2, 2);
    run(&NpCollector, &deterministic, point_env().as_mut(), None, "point-robot");
    let updates: Vec<usize> = (1..=20).map(|k| 20 * k).collect();
    assert_eq!(deterministic.infers(), updates);
    let with_redraws: Vec<usize> = (1..=20).flat_map(|k| [20 * (k - 1), 20 * k]).skip(1).collect();
    assert_eq!(sampled.infers(), with_redraws);
}

#[test]
fn offline_schedules() {
    let p = CountingPolicy::new(2, 2);
    let buffer = offline_buffer(2, 2, 50, 0.0);
    let log = run(&OfflineCollector, &p, point_env().as_mut(), Some(&buffer), "point-robot");
    assert_eq!(z_contexts(&log), (1..=20).map(|k| Some(20 * k)).collect::<Vec<_>>());
    assert_eq!(log.trajectories[19].z_context, Some(400));
    assert!(p.acts().iter().all(|a| a.deterministic && a.z_rows > 0.0));

    let buffer = offline_buffer(1, 1, 50, 0.0);
    let log = run(
        &OfflineCollector,
        &CountingPolicy::new(1, 1),
        &mut LineEnv::new(None),
        Some(&buffer),
        "cheetah-vel",
    );
    assert_eq!(z_contexts(&log), vec![Some(200), Some(400), Some(600)]);
    assert_eq!(context_lens(&log), vec![200, 400, 600]);
}

#[test]
fn every_record_carries_the_z_it_ran() {
    // CountingPolicy's z is [rows, mean reward]: the prior is [0, 0], a posterior starts with
    // the rows it was inferred from.
    let offline = offline_buffer(1, 1, 50, 0.0);
    for protocol in Protocol::ALL {
        let p = CountingPolicy::new(1, 1);
        let log = run(protocol.collector(), &p, &mut LineEnv::new(None), Some(&offline), "cheetah-vel");
        for t in &log.trajectories {
            assert_eq!(t.z.len(), 2, "{protocol}");
            assert_eq!(t.z[0], t.z_context.map_or(0.0, |rows| rows as f32), "{protocol}");
        }
    }
}

#[test]
fn collectors_reject_missing_or_mismatched_data() {
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let p = CountingPolicy::new(2, 2);
    let mut rng = stream(0, &["test"]);
    let mut go = |c: &dyn ContextCollector, p: &CountingPolicy, b: Option<&TaskBuffer>| {
        c.run(p, point_env().as_mut(), b, &cfg, &mut rng, 0).unwrap_err()
    };
    assert_eq!(go(&OfflineCollector, &p, None), ProtocolError::MissingOffline);
    assert_eq!(go(&OfflineCollector, &p, Some(&TaskBuffer::new(2, 2))), ProtocolError::EmptyOffline);
    let e = go(&OfflineCollector, &p, Some(&offline_buffer(2, 3, 5, 0.0))).to_string();
    assert!(e.contains("offline buffer's action is 3 wide") && e.contains("expects 2"), "{e}");
    let e = go(&NpCollector, &CountingPolicy::new(3, 2), None).to_string();
    assert!(e.contains("env's observation is 2 wide"), "{e}");
    let zero = ProtocolConfig { max_path_length: 0, ..cfg.clone() };
    let e =
        OnlineCollector.run(&p, point_env().as_mut(), None, &zero, &mut stream(0, &["t"]), 0).unwrap_err();
    assert!(e.to_string().contains("max_path_length"), "{e}");
}

fn buffers() -> BTreeMap<usize, TaskBuffer> {
    [2, 6, 10].into_iter().map(|t| (t, offline_buffer(2, 2, 40, -(t as f32)))).collect()
}

fn evaluate_point(protocol: Protocol, seed: u64) -> ProtocolResult {
    let (family, buffers) = (PointRobot::dense(), buffers());
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let p = CountingPolicy::new(2, 2);
    evaluate(&p, &family, &[2, 6, 10], protocol.collector(), &|t| buffers.get(&t), &cfg, seed).unwrap()
}

#[test]
fn evaluate_is_deterministic_and_thread_count_independent() {
    for protocol in Protocol::ALL {
        let a = evaluate_point(protocol, 7);
        assert_eq!(a, evaluate_point(protocol, 7), "{protocol}");
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        assert_eq!(a, pool.install(|| evaluate_point(protocol, 7)), "{protocol} on one thread");
        assert_eq!(
            (a.tasks.len(), a.tasks[0].runs.len(), a.protocol.as_str()),
            (3, 2, protocol.to_string().as_str())
        );
        assert!(a.tasks.iter().all(|t| t.all_returns.len() == 20));
    }
    assert_ne!(
        evaluate_point(Protocol::Np, 7),
        evaluate_point(Protocol::Np, 8),
        "random exploration follows the seed"
    );
}

#[test]
fn evaluate_derives_each_run_stream_from_protocol_task_and_repeat() {
    let result = evaluate_point(Protocol::Np, 7);
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let mut env = PointRobot::dense().make_env(6);
    let mut rng = stream(7, &["eval", "np", "6", "1"]);
    let alone = NpCollector.run(&CountingPolicy::new(2, 2), env.as_mut(), None, &cfg, &mut rng, 0).unwrap();
    assert_eq!(result.tasks[1].runs[1], alone);
    assert_ne!(result.tasks[1].runs[0], alone, "repeats draw from different streams");
}

#[test]
fn evaluate_reports_bad_input() {
    let (family, p) = (PointRobot::dense(), CountingPolicy::new(2, 2));
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let offline = Protocol::Offline.collector();
    let e = evaluate(&p, &family, &[2, 40], offline, &|_| None, &cfg, 0).unwrap_err();
    assert_eq!(e, ProtocolError::TaskOutOfRange { task: 40, num_tasks: 40 });
    let e = evaluate(&p, &family, &[2, 6], offline, &|_| None, &cfg, 0).unwrap_err().to_string();
    assert!(e.starts_with("task 2, repeat 0:") && e.contains("offline buffer"), "{e}");
    let e = evaluate(&p, &family, &[], offline, &|_| None, &cfg, 0).unwrap_err().to_string();
    assert!(e.contains("at least one task"), "{e}");
    let bad = ProtocolConfig { num_evals: 0, ..cfg };
    let e = evaluate(&p, &family, &[2], offline, &|_| None, &bad, 0).unwrap_err().to_string();
    assert!(e.contains("num_evals"), "{e}");
}

fn log(returns: &[f64]) -> EpisodeLog {
    let traj = |&ret: &f64| TrajectoryRecord {
        ret,
        len: 20,
        context_len: 0,
        z_context: None,
        z: vec![],
        exploration: vec![],
        z_source: None,
    };
    EpisodeLog { trajectories: returns.iter().map(traj).collect() }
}

#[test]
fn aggregation_takes_the_last_trajectory_and_truncates_curves_to_the_shortest_repeat() {
    let a = super::evaluate::TaskResult::from_runs(3, vec![log(&[1.0, 2.0, 3.0]), log(&[4.0, 5.0])]);
    assert_eq!((a.task, a.final_return, a.all_returns.clone()), (3, 4.0, vec![2.5, 3.5]));
    let b = super::evaluate::TaskResult::from_runs(5, vec![log(&[-1.0]), log(&[0.0])]);
    assert_eq!((b.final_return, b.all_returns.clone()), (-0.5, vec![-0.5]));
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let r = super::evaluate::aggregate("online", 9, &cfg, vec![a, b]);
    assert_eq!((r.average_return, r.average_curve), (1.75, vec![1.0]));
}

#[test]
fn protocol_names_round_trip() {
    #[derive(Deserialize)]
    struct Wrapper {
        p: Protocol,
    }
    for (p, name) in [(Protocol::Offline, "offline"), (Protocol::Online, "online"), (Protocol::Np, "np")] {
        assert_eq!((p.to_string(), name.parse::<Protocol>().unwrap()), (name.to_owned(), p));
        assert_eq!(toml::from_str::<Wrapper>(&format!("p = \"{name}\"")).unwrap().p, p);
    }
    let e = "np-online".parse::<Protocol>().unwrap_err().to_string();
    assert!(e.contains("np-online") && e.contains("offline, online, np"), "{e}");
    let text = toml::to_string(&log(&[2.5]).trajectories[0]).unwrap();
    assert!(text.contains("return = 2.5"), "{text}");
}
