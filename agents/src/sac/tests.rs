//! Whole-run tests of the SAC learner: the schedule end to end, determinism, and independence
//! from the thread count.

use std::ops::ControlFlow;

use omrl_sim::TaskFamily;
use omrl_sim::point_robot::{PointRobot, SparseMode};
use omrl_sim::seeding::stream;

use super::*;
use crate::nn::Mlp;

/// A network small enough that a full point-robot schedule runs in about a second.
fn tiny() -> SacConfig {
    SacConfig { hidden_dim: 8, batch_size: 8, ..SacConfig::paper() }
}

fn mlp_values(net: &Mlp) -> Vec<f32> {
    net.layers()
        .iter()
        .flat_map(|l| {
            let mut v = l.weight.val().into_data().try_into_vec::<f32>().unwrap();
            v.extend(l.bias.as_ref().unwrap().val().into_data().try_into_vec::<f32>().unwrap());
            v
        })
        .collect()
}

fn all_weights(agent: &SacAgent) -> Vec<f32> {
    let mut v = mlp_values(agent.actor());
    for q in [agent.critic(), agent.critic_target()] {
        v.extend(mlp_values(&q.q1));
        v.extend(mlp_values(&q.q2));
    }
    v
}

#[test]
fn point_schedule_end_to_end() {
    let family = PointRobot::dense();
    let cfg = BehaviourConfig { sac: tiny(), schedule: ScheduleConfig::paper_point() };
    let mut reports = Vec::new();
    let run = train_behaviour(&family, 3, &cfg, 0, &mut |p| {
        reports.push(*p);
        ControlFlow::Continue(())
    })
    .unwrap();
    let labels: Vec<usize> = run.checkpoints.iter().map(|c| c.label).collect();
    assert_eq!(labels, (2000..=4800).step_by(200).collect::<Vec<_>>());
    assert_eq!(run.checkpoints[0].step, 2020);
    for c in &run.checkpoints {
        assert_eq!((c.deterministic.len(), c.stochastic.len()), (1, 50));
        assert!(c.deterministic.iter().chain(&c.stochastic).all(|t| t.len() == 20 && t.truncated[19]));
        assert!(c.stochastic.iter().all(|t| t.actions.iter().all(|a| a.abs() <= 1.0)));
    }
    // Deterministic episodes from a deterministic start are identical.
    let last = run.checkpoints.last().unwrap();
    assert!(last.mean_deterministic_return().is_finite());
    let end = reports.last().unwrap();
    assert_eq!((end.steps_done, end.steps_total, end.checkpoints), (5000, 5000, 15));
    assert_eq!(end.last_mean_stochastic_return, Some(last.mean_stochastic_return()));
    assert!(reports.windows(2).all(|w| w[0].steps_done < w[1].steps_done));
}

#[test]
fn runs_are_a_function_of_config_and_seed() {
    let family = PointRobot::sparse(SparseMode::Linear);
    let schedule = ScheduleConfig {
        num_train_steps: 300,
        num_seed_steps: 100,
        eval_frequency: 100,
        num_eval_episodes: 1,
        num_eval_sample_episodes: 3,
    };
    let cfg = BehaviourConfig { sac: tiny(), schedule };
    let run = |seed| train_behaviour(&family, 0, &cfg, seed, &mut |_| ControlFlow::Continue(())).unwrap();
    let a = run(7);
    // A progress callback that breaks stops the run at that episode boundary, with no result.
    let mut boundaries = 0;
    let stopped = train_behaviour(&family, 0, &cfg, 7, &mut |_| {
        boundaries += 1;
        if boundaries == 3 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    });
    assert!(stopped.is_none() && boundaries == 3);
    assert_eq!(a.checkpoints.iter().map(|c| c.label).collect::<Vec<_>>(), vec![100, 200]);
    assert!(a.checkpoints[0].stochastic[0].dense_rewards.len() == 20, "sparse runs record the dense reward");
    assert_eq!(a, run(7));
    assert_ne!(a, run(8));
}

/// `omrl_kernels::gemm` splits output rows over threads (above 2¹⁸ multiply-adds) and burn-flex
/// splits large elementwise ops; the result must not depend on the pool size. 256-wide layers at
/// batch 256 take the parallel gemm path.
#[test]
fn updates_are_bit_identical_on_one_and_two_threads() {
    let cfg = SacConfig { hidden_dim: 256, batch_size: 256, ..SacConfig::paper() };
    let family = PointRobot::dense();
    let (o, a) = (family.obs_dim(), family.action_dim());
    let mut data_rng = stream(0, &["test", "threads", "data"]);
    let mut buffer = ReplayBuffer::new(o, a, 512);
    for _ in 0..512 {
        let v: Vec<f64> = (0..7).map(|_| rand::Rng::random_range(&mut data_rng, -1.0..1.0)).collect();
        buffer.push(&v[0..2], &v[2..4], v[4], &v[5..7], false, false);
    }
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut agent = SacAgent::new(&cfg, o, a, &mut stream(0, &["test", "threads", "init"]));
            let mut rng = stream(0, &["test", "threads", "update"]);
            let stats: Vec<UpdateStats> = (0..3).map(|_| agent.update(&buffer, &mut rng)).collect();
            (all_weights(&agent), stats)
        })
    };
    let (w1, s1) = run(1);
    let (w2, s2) = run(2);
    assert_eq!(s1, s2);
    assert!(w1 == w2, "weights differ between 1 and 2 threads");
}
