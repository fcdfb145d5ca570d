//! IDAQ's worked schedules (docs/methods.md §5.2, §5.3), its farthest-point rule, determinism through
//! [`evaluate`] and its errors.

use omrl_sim::point_robot::PointRobot;
use omrl_sim::seeding::stream;
use omrl_sim::{Env, Step, TaskFamily};
use rand::{Rng, RngCore};

use super::super::testkit::{CountingPolicy, offline_buffer};
use super::super::*;
use super::farthest;
use crate::backbone::{ContextLayout, TaskBuffer};

/// z = `[rows, mean reward + bonus]`; action = `z[1]` clamped to `[−1, 1]`, so with
/// [`ActionEnv`] a trajectory's return is `H · z[1]` and a posterior beats the z it came from
/// exactly when `bonus > 0`. Draws nothing from the RNG, unless `sampling`: then a posterior
/// z's `z[1]` gets a uniform `[0, 0.001)` draw added ([`MetaPolicy::samples_z`]). Counts its
/// `infer` calls.
#[derive(Default)]
struct ScorePolicy {
    bonus: f32,
    sampling: bool,
    infers: std::sync::atomic::AtomicUsize,
}

impl ScorePolicy {
    fn new(bonus: f32) -> Self {
        Self { bonus, ..Self::default() }
    }

    fn infers(&self) -> usize {
        self.infers.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl MetaPolicy for ScorePolicy {
    fn context_layout(&self) -> ContextLayout {
        ContextLayout { obs_dim: 1, action_dim: 1, with_next_obs: false }
    }

    fn latent_dim(&self) -> usize {
        2
    }

    fn infer(&self, context: &[f32], rng: &mut dyn RngCore) -> Vec<f32> {
        self.infers.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let rows = context.chunks_exact(3).count();
        let mean = context.chunks_exact(3).map(|r| r[2]).sum::<f32>() / rows as f32;
        let draw = if self.sampling { rng.random_range(0.0..0.001) } else { 0.0 };
        vec![rows as f32, mean + self.bonus + draw]
    }

    fn samples_z(&self) -> bool {
        self.sampling
    }

    fn act(&self, _obs: &[f64], z: &[f32], _deterministic: bool, _rng: &mut dyn RngCore) -> Vec<f64> {
        vec![f64::from(z[1]).clamp(-1.0, 1.0)]
    }
}

/// Reward = the action, horizon `horizon`, observation 0, termination after `terminate_at` steps
/// if set; its reset draws nothing, so a run's only draws are IDAQ's candidate draws.
#[derive(Clone)]
struct ActionEnv {
    horizon: usize,
    terminate_at: Option<usize>,
    t: usize,
}

impl ActionEnv {
    fn new(horizon: usize) -> Self {
        Self { horizon, terminate_at: None, t: 0 }
    }
}

impl Env for ActionEnv {
    fn obs_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn horizon(&self) -> usize {
        self.horizon
    }
    fn reset(&mut self, _rng: &mut dyn RngCore) -> Vec<f64> {
        self.t = 0;
        vec![0.0]
    }
    fn step(&mut self, action: &[f64]) -> Step {
        self.t += 1;
        Step {
            obs: vec![0.0],
            reward: action[0],
            dense_reward: None,
            terminated: self.terminate_at == Some(self.t),
            truncated: self.t >= self.horizon,
        }
    }
    fn clone_box(&self) -> Box<dyn Env> {
        Box::new(self.clone())
    }
}

/// Ten train-task z's `[i, q_i]` with distinct qualities in `[−0.45, 0.45]`.
fn pool() -> Vec<Vec<f32>> {
    (0..10).map(|i| vec![i as f32, 0.1 * ((i * 7) % 10) as f32 - 0.45]).collect()
}

/// A collector on [`pool`] with `family`'s docs/methods.md §5.3 K and exploration count.
fn reference_collector(family: &str) -> IdaqCollector {
    let idaq = omrl_sim::family_by_name(family).unwrap().reference().idaq;
    let c = IdaqCollector::from_pool(pool(), idaq.candidates).unwrap();
    c.with_exploration_trajectories(idaq.exploration_trajectories)
}

fn run_idaq(c: &IdaqCollector, bonus: f32, horizon: usize, family: &str) -> EpisodeLog {
    run_with(c, bonus, &mut ActionEnv::new(horizon), family)
}

fn run_with(c: &IdaqCollector, bonus: f32, env: &mut ActionEnv, family: &str) -> EpisodeLog {
    let cfg = ProtocolConfig::reference(family).unwrap();
    c.run(&ScorePolicy::new(bonus), env, None, &cfg, &mut stream(0, &["idaq-test"]), 0).unwrap()
}

fn sources(log: &EpisodeLog) -> Vec<ZSource> {
    log.trajectories.iter().map(|t| t.z_source.unwrap()).collect()
}

/// The train task of each exploration trajectory, as docs/methods.md §5.2 step 1 picks it from the candidates
/// the run stream draws (the only draws of these runs).
fn expected_exploration(pool: &[Vec<f32>], k: usize, n: usize) -> Vec<usize> {
    let mut rng = stream(0, &["idaq-test"]);
    let mut used: Vec<Vec<f32>> = Vec::new();
    (0..n)
        .map(|j| {
            let candidates: Vec<usize> = (0..k).map(|_| rng.random_range(0..pool.len())).collect();
            let i = pick(&candidates, pool, &used);
            assert!(candidates.contains(&i));
            if j == 0 {
                assert_eq!(i, candidates[0], "with U empty the first candidate wins");
            }
            used.push(pool[i].clone());
            i
        })
        .collect()
}

/// The pool index [`farthest`] picks among the pool's `candidates`.
fn pick(candidates: &[usize], pool: &[Vec<f32>], used: &[Vec<f32>]) -> usize {
    candidates[farthest(candidates.iter().map(|&i| pool[i].as_slice()), used)]
}

/// The first index of the highest of `returns`.
fn argmax(returns: &[f64]) -> usize {
    (1..returns.len()).fold(0, |b, i| if returns[i] > returns[b] { i } else { b })
}

#[test]
fn farthest_point_selection_on_a_hand_made_pool() {
    let pool = vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![0.0, 3.0], vec![0.1, 0.0], vec![-1.0, 0.0]];
    assert_eq!(pick(&[3, 1, 2], &pool, &[]), 3, "U empty: the first candidate");
    // Distances to [0, 0]: task 3 0.005, task 1 0.5, task 2 4.5.
    assert_eq!(pick(&[3, 1, 2, 1], &pool, &[vec![0.0, 0.0]]), 2);
    // To U = {[0, 0], [0, 3]}: task 1 min(0.5, 5) = 0.5, task 2 0, task 3 min(0.005, 4.505).
    assert_eq!(pick(&[2, 3, 1], &pool, &[vec![0.0, 0.0], vec![0.0, 3.0]]), 1);
    assert_eq!(pick(&[3, 4, 1], &pool, &[vec![0.0, 0.0]]), 4, "ties (0.5): the first");
    assert_eq!(pick(&[3, 1, 4], &pool, &[vec![0.0, 0.0]]), 1, "ties (0.5): the first");
    assert_eq!(pick(&[0, 0], &pool, &[vec![0.0, 0.0]]), 0, "all at distance 0");
}

#[test]
fn point_schedule_with_improving_posteriors() {
    let c = reference_collector("point-robot");
    assert_eq!((c.candidates_k(), c.exploration_trajectories()), (20, 10));
    let log = run_idaq(&c, 0.01, 20, "point-robot");
    let t = &log.trajectories;
    assert_eq!(t.len(), 20);
    assert!(t.iter().all(|t| t.len == 20 && t.exploration.is_empty()));

    // Trajectories 1–10: diverse train-task z's, each from an empty context.
    let explored = expected_exploration(&pool(), 20, 10);
    let mut distinct = explored.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert!(distinct.len() >= 8, "farthest-point selection spreads the picks: {explored:?}");
    for (k, &index) in explored.iter().enumerate() {
        assert_eq!(t[k].z_source, Some(ZSource::TrainTask { index }), "trajectory {}", k + 1);
        assert_eq!((t[k].context_len, t[k].z_context, &t[k].z), (0, None, &pool()[index]));
        assert!((t[k].ret - 20.0 * f64::from(pool()[index][1])).abs() < 1e-9);
    }
    let returns: Vec<f64> = t.iter().map(|t| t.ret).collect();
    let best = argmax(&returns[..10]);

    // Trajectory 11: z from the best exploration trajectory alone; every posterior beats S*, so
    // each joins the context and the next z comes from all of it.
    for k in 10..19 {
        let rows = 20 * (k - 9);
        assert_eq!(t[k].z_source, Some(ZSource::Posterior), "trajectory {}", k + 1);
        assert_eq!((t[k].context_len, t[k].z_context), (rows, Some(rows)), "trajectory {}", k + 1);
        assert!(t[k].ret > returns[..k].iter().copied().fold(f64::MIN, f64::max));
    }
    let q_best = 20.0 * (f64::from(pool()[explored[best]][1] + 0.01));
    assert!((t[10].ret - q_best).abs() < 1e-4, "{} vs {q_best}", t[10].ret);

    // Trajectory 20 (reported): z* = the z of trajectory 19, the best so far.
    assert_eq!((t[19].z_source, &t[19].z), (Some(ZSource::Best { trajectory: 18 }), &t[18].z));
    assert_eq!((t[19].ret, t[19].context_len, t[19].z_context), (t[18].ret, 200, Some(180)));
}

#[test]
fn point_schedule_with_failing_posteriors_reverts_to_the_best() {
    let c = IdaqCollector::from_pool(pool(), 20).unwrap();
    assert_eq!(c.exploration_trajectories(), 10, "IDAQ's own default");
    let log = run_idaq(&c, -0.01, 20, "point-robot");
    let t = &log.trajectories;
    let explored = expected_exploration(&pool(), 20, 10);
    let returns: Vec<f64> = t.iter().map(|t| t.ret).collect();
    let best = argmax(&returns[..10]);
    // Trajectory 11 runs the posterior of the best one and loses; the revert restores the best's
    // pre-trajectory context (empty) and the belief that produced it, the train task's z.
    assert_eq!(
        (t[10].z_source, t[10].context_len, t[10].z_context),
        (Some(ZSource::Posterior), 20, Some(20))
    );
    assert!(t[10].ret < returns[best]);
    let rerun = Some(ZSource::TrainTask { index: explored[best] });
    for (k, t) in t.iter().enumerate().take(19).skip(11) {
        assert_eq!((t.z_source, t.context_len, t.z_context), (rerun, 0, None), "trajectory {}", k + 1);
        assert_eq!(t.ret, returns[best]);
    }
    assert_eq!(t[19].z_source, Some(ZSource::Best { trajectory: best }), "ties keep the first best");
    assert_eq!(t[19].ret, returns[best]);
}

#[test]
fn budget_600_schedule_is_two_explorations_then_the_best_of_them() {
    let c = reference_collector("cheetah-vel");
    assert_eq!((c.candidates_k(), c.exploration_trajectories()), (5, 2));
    for bonus in [0.01, -0.01] {
        let log = run_idaq(&c, bonus, 200, "cheetah-vel");
        let t = &log.trajectories;
        let explored = expected_exploration(&pool(), 5, 2);
        let best = argmax(&[t[0].ret, t[1].ret]);
        let expected = vec![
            ZSource::TrainTask { index: explored[0] },
            ZSource::TrainTask { index: explored[1] },
            ZSource::Best { trajectory: best },
        ];
        assert_eq!(sources(&log), expected);
        assert_eq!(t[2].ret, t[best].ret, "the reported trajectory reruns the better exploration z");
        assert_eq!(
            t.iter().map(|t| (t.len, t.context_len, t.z_context)).collect::<Vec<_>>(),
            vec![(200, 0, None), (200, 0, None), (200, 200, None)],
            "trajectory 3 starts from the best context but runs the pool z*"
        );
    }
    // IDAQ's own 10 under the 600-step budget: all three are exploration passes and the third
    // is forced to z* (the cheetah-style pure selection), with the same reported return.
    let ten = c.clone().with_exploration_trajectories(10);
    let (log, two) = (run_idaq(&ten, 0.01, 200, "cheetah-vel"), run_idaq(&c, 0.01, 200, "cheetah-vel"));
    assert_eq!(sources(&log), sources(&two));
    assert_eq!((log.trajectories[2].ret, log.trajectories[2].context_len), (two.trajectories[2].ret, 0));
}

#[test]
fn early_termination_runs_z_star_on_every_trajectory_that_reaches_the_budget() {
    // 50-step episodes under the 600-step budget: from 400 reported transitions on, every pass
    // is final (400 + 200 ≥ 600, …, 550 + 200 ≥ 600), so z* runs four times.
    let c = IdaqCollector::from_pool(pool(), 5).unwrap().with_exploration_trajectories(2);
    let mut env = ActionEnv { terminate_at: Some(50), ..ActionEnv::new(200) };
    let log = run_with(&c, 0.01, &mut env, "cheetah-vel");
    let t = &log.trajectories;
    assert!(t.iter().all(|t| t.len == 50));
    let explored = expected_exploration(&pool(), 5, 2);
    let mut expected =
        vec![ZSource::TrainTask { index: explored[0] }, ZSource::TrainTask { index: explored[1] }];
    expected.extend([ZSource::Posterior; 6]);
    expected.extend([ZSource::Best { trajectory: 7 }; 4]);
    assert_eq!(sources(&log), expected, "a rerun of z* ties S* and leaves the best in place");
    // Each improving posterior adds its 50 rows; the first z* rerun loses and the context
    // reverts to the one trajectory 8 started from.
    let contexts = vec![0, 0, 50, 100, 150, 200, 250, 300, 350, 300, 300, 300];
    assert_eq!(t.iter().map(|t| t.context_len).collect::<Vec<_>>(), contexts);
    assert!(t[8..].iter().all(|r| r.ret == t[7].ret && r.z_context == Some(300)));
}

#[test]
fn posterior_passes_of_a_sampling_policy_run_the_farthest_of_k_draws() {
    // Improving posteriors (bonus 0.01 ≫ the 0.001 draws): passes 11–19 are posterior passes on
    // a belief inferred from a context, so each draws K = 20 samples of it; pass 20 runs z*.
    let c = reference_collector("point-robot");
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let (plain, sampled) = (ScorePolicy::new(0.01), ScorePolicy { sampling: true, ..ScorePolicy::new(0.01) });
    let run =
        |p: &ScorePolicy| c.run(p, &mut ActionEnv::new(20), None, &cfg, &mut stream(0, &["idaq-test"]), 0);
    // Inferences: one per new best trajectory (the belief after it), one at pass 11 (from the
    // best's updated context), and for the sampling policy K per posterior pass.
    let expected = |log: &EpisodeLog, per_pass: usize| {
        let returns: Vec<f64> = log.trajectories.iter().map(|t| t.ret).collect();
        let bests = (0..returns.len()).filter(|&k| returns[..k].iter().all(|&r| returns[k] > r)).count();
        bests + 1 + 9 * per_pass
    };
    let (a, b) = (run(&plain).unwrap(), run(&sampled).unwrap());
    assert_eq!(plain.infers(), expected(&a, 0));
    assert_eq!(sampled.infers(), expected(&b, 20));
    for log in [&a, &b] {
        let phases: Vec<ZSource> = sources(log)[10..].to_vec();
        assert_eq!(phases[..9], [ZSource::Posterior; 9]);
        assert_eq!(phases[9], ZSource::Best { trajectory: 18 });
        assert_eq!(log.trajectories[19].z, log.trajectories[18].z, "the reported trajectory runs z*");
    }
    let again = run(&ScorePolicy { sampling: true, ..ScorePolicy::new(0.01) }).unwrap();
    assert_eq!(again, b, "the draws come from the run's stream");
}

#[test]
fn a_budget_of_one_trajectory_keeps_the_exploration_z() {
    let c = IdaqCollector::from_pool(pool(), 5).unwrap();
    let cfg = ProtocolConfig { num_steps_per_eval: 20, ..ProtocolConfig::reference("point-robot").unwrap() };
    let mut env = ActionEnv::new(20);
    let log = c.run(&ScorePolicy::new(0.0), &mut env, None, &cfg, &mut stream(0, &["idaq-test"]), 0).unwrap();
    let index = expected_exploration(&pool(), 5, 1)[0];
    assert_eq!(sources(&log), vec![ZSource::TrainTask { index }]);
}

/// Task t's rewards are `−100·t + row`, so the mean of any rows orders the tasks.
fn train_buffers() -> Vec<TaskBuffer> {
    (0..6).map(|t| offline_buffer(2, 2, 40, -100.0 * t as f32)).collect()
}

fn evaluate_idaq(seed: u64) -> ProtocolResult {
    let (family, buffers, p) = (PointRobot::dense(), train_buffers(), CountingPolicy::new(2, 2));
    let train: Vec<&TaskBuffer> = buffers.iter().collect();
    let idaq = IdaqCollector::reference(&p, &train, "point-robot", 16, seed).unwrap();
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    evaluate(&p, &family, &[2, 6, 10], &idaq, &|_| None, &cfg, seed).unwrap()
}

#[test]
fn evaluate_is_deterministic_and_thread_count_independent() {
    let a = evaluate_idaq(7);
    assert_eq!(a, evaluate_idaq(7));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    assert_eq!(a, pool.install(|| evaluate_idaq(7)), "one thread");
    assert_eq!((a.protocol.as_str(), a.tasks.len(), a.tasks[0].runs.len()), ("idaq", 3, 2));
    for run in a.tasks.iter().flat_map(|t| &t.runs) {
        let s = sources(run);
        assert_eq!(s.len(), 20);
        assert!(s[..10].iter().all(|s| matches!(s, ZSource::TrainTask { .. })));
        assert!(matches!(s[19], ZSource::Best { .. }));
    }
}

#[test]
fn the_pool_follows_the_seed_and_the_embedding_batch() {
    let (buffers, p) = (train_buffers(), CountingPolicy::new(2, 2));
    let train: Vec<&TaskBuffer> = buffers.iter().collect();
    let a = IdaqCollector::new(&p, &train, 16, 20, 3).unwrap();
    assert_eq!(a, IdaqCollector::new(&p, &train, 16, 20, 3).unwrap());
    assert_ne!(a.pool(), IdaqCollector::new(&p, &train, 16, 20, 4).unwrap().pool());
    assert_eq!(p.infers(), vec![16; 18], "one inference of N = 16 rows per train task");
    assert!(a.pool().iter().all(|z| z[0] == 16.0));
    // The pool keeps the train order.
    assert!(a.pool().windows(2).all(|w| w[0][1] > w[1][1]), "{:?}", a.pool());
}

#[test]
fn bad_input_is_an_error() {
    let p = CountingPolicy::new(2, 2);
    let (good, empty, wide) =
        (offline_buffer(2, 2, 5, 0.0), TaskBuffer::new(2, 2), offline_buffer(2, 3, 5, 0.0));
    let new = |train: &[&TaskBuffer], n, k| IdaqCollector::new(&p, train, n, k, 0).unwrap_err().to_string();
    let e = new(&[], 16, 20);
    assert!(e.contains("at least one train task"), "{e}");
    let e = new(&[&good, &empty], 16, 20);
    assert!(e.contains("train buffer 1") && e.contains("empty"), "{e}");
    let e = new(&[&wide], 16, 20);
    assert!(e.contains("train buffer 0") && e.contains("action is 3 wide"), "{e}");
    assert!(new(&[&good], 0, 20).contains("embedding_batch_size"));
    assert!(new(&[&good], 16, 0).contains("candidates_k"));
    let e = IdaqCollector::from_pool(vec![vec![0.0; 2], vec![0.0; 3]], 5).unwrap_err().to_string();
    assert!(e.contains("candidate z 1 is 3 wide"), "{e}");

    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let go = |c: &IdaqCollector, cfg: &ProtocolConfig| {
        let mut env = PointRobot::dense().make_env(2);
        c.run(&p, env.as_mut(), None, cfg, &mut stream(0, &["t"]), 0).unwrap_err().to_string()
    };
    let c = IdaqCollector::from_pool(vec![vec![0.0; 2]], 5).unwrap();
    assert!(go(&c.clone().with_exploration_trajectories(0), &cfg).contains("exploration_trajectories"));
    let e = go(&IdaqCollector::from_pool(vec![vec![0.0; 3]], 5).unwrap(), &cfg);
    assert!(e.contains("pool's z is 3 wide") && e.contains("expects 2"), "{e}");
    assert!(go(&c, &ProtocolConfig { max_path_length: 0, ..cfg.clone() }).contains("max_path_length"));
    let e = evaluate(&CountingPolicy::new(3, 2), &PointRobot::dense(), &[2], &c, &|_| None, &cfg, 0)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("task 2, repeat 0:") && e.contains("observation is 2 wide"), "{e}");
}

#[test]
fn reference_values_and_log_serde() {
    let values = |family: &str| {
        let idaq = omrl_sim::family_by_name(family).unwrap().reference().idaq;
        (idaq.candidates, idaq.exploration_trajectories)
    };
    for family in ["point-robot", "sparse-point-robot", "sparse-point-robot-idaq-c"] {
        assert_eq!(values(family), (20, 10));
    }
    for family in ["cheetah-vel", "hopper-rand-params", "walker-rand-params"] {
        assert_eq!(values(family), (5, 2));
    }
    let log = run_idaq(&IdaqCollector::from_pool(pool(), 5).unwrap(), 0.01, 200, "cheetah-vel");
    let json = serde_json::to_string(&log).unwrap();
    assert!(
        json.contains(r#""z_source":{"train_task":{"index":"#) && json.contains(r#"{"best":{"trajectory":"#)
    );
    assert_eq!(serde_json::from_str::<EpisodeLog>(&json).unwrap(), log);
    // Logs of the other collectors neither write nor need the field.
    let old = r#"{"return":1.5,"len":20,"context_len":0,"z_context":null,"exploration":[]}"#;
    let record: TrajectoryRecord = serde_json::from_str(old).unwrap();
    assert_eq!((record.z_source, record.z.is_empty()), (None, true));
    assert_eq!(serde_json::to_string(&record).unwrap(), old);
}
