//! The collectors with a step-by-step belief (BOReL, docs/methods.md §4.4): z follows every
//! transition that joins the context and, within a trajectory, every transition so far; a
//! trajectory kept out of the context leaves the belief as it was; the offline protocol feeds
//! contiguous offline rows.

use omrl_sim::TaskFamily;
use omrl_sim::point_robot::PointRobot;
use omrl_sim::seeding::stream;

use super::testkit::{CountingPolicy, offline_buffer};
use super::*;

fn run(
    c: &dyn ContextCollector,
    p: &CountingPolicy,
    offline: Option<&crate::backbone::TaskBuffer>,
) -> EpisodeLog {
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let mut env = PointRobot::dense().make_env(2);
    c.run(p, env.as_mut(), offline, &cfg, &mut stream(0, &["belief-test"]), 0).unwrap()
}

/// The z rows of the deterministic (reported-trajectory) act calls.
fn deterministic_rows(p: &CountingPolicy) -> Vec<f32> {
    p.acts().iter().filter(|a| a.deterministic).map(|a| a.z_rows).collect()
}

#[test]
fn online_belief_follows_every_step_across_trajectories() {
    let p = CountingPolicy::filtering(2, 2);
    let log = run(&OnlineCollector, &p, None);
    assert_eq!(log.trajectories.len(), 20);
    let expected: Vec<f32> = (0..400).map(|k| k as f32).collect();
    assert_eq!(deterministic_rows(&p), expected, "z after every transition so far, no threshold");
    let starts: Vec<Option<usize>> = log.trajectories.iter().map(|t| t.z_context).collect();
    assert_eq!(starts[0], None);
    assert!(starts[1..].iter().enumerate().all(|(k, r)| *r == Some(20 * (k + 1))), "{starts:?}");
    assert!(p.infers().is_empty(), "the filter, not infer, gives z");
}

#[test]
fn np_evaluation_steps_update_a_scratch_belief_only() {
    let p = CountingPolicy::filtering(2, 2);
    let log = run(&NpCollector, &p, None);
    let expected: Vec<f32> = (0..20).flat_map(|k| (0..20).map(move |j| (20 * (k + 1) + j) as f32)).collect();
    assert_eq!(deterministic_rows(&p), expected, "evaluation runs on the exploration context plus itself");
    for (k, t) in log.trajectories.iter().enumerate() {
        assert_eq!(t.z[0], (20 * (k + 1)) as f32, "only the exploration rows persist");
    }
}

#[test]
fn offline_belief_reads_contiguous_offline_rows() {
    let p = CountingPolicy::filtering(2, 2);
    let buffer = offline_buffer(2, 2, 50, 0.0);
    let log = run(&OfflineCollector, &p, Some(&buffer));
    for (k, t) in log.trajectories.iter().enumerate() {
        // One stored trajectory, so every draw is rows 0..20: rewards 0..19, mean 9.5.
        assert_eq!(t.z, vec![(20 * (k + 1)) as f32, 9.5], "trajectory {k}");
    }
    let expected: Vec<f32> = (0..20).flat_map(|k| (0..20).map(move |j| (20 * (k + 1) + j) as f32)).collect();
    assert_eq!(deterministic_rows(&p), expected);
}
