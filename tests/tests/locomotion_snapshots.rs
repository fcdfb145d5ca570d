//! Snapshots of the first steps of a seeded random-action rollout of each locomotion family
//! (issue 5), at full precision: rapier runs with `enhanced-determinism` and omrl's own code uses
//! portable math, so the values are the same bits on every machine (docs/determinism.md).

use omrl_sim::family_by_name;
use omrl_sim::locomotion::speed::rollout;

fn first_steps(name: &str) -> serde_json::Value {
    let family = family_by_name(name).expect("registered");
    let rows = rollout(family.as_ref(), 7, 2024, Some(5));
    serde_json::Value::Array(
        rows.iter()
            .map(|r| {
                serde_json::json!({
                    "t": r.t,
                    "obs": r.obs,
                    "action": r.action,
                    "reward": r.reward,
                    "terminated": r.terminated,
                })
            })
            .collect(),
    )
}

#[test]
fn cheetah_vel_first_steps() {
    insta::assert_json_snapshot!(first_steps("cheetah-vel"));
}

#[test]
fn hopper_rand_params_first_steps() {
    insta::assert_json_snapshot!(first_steps("hopper-rand-params"));
}

#[test]
fn walker_rand_params_first_steps() {
    insta::assert_json_snapshot!(first_steps("walker-rand-params"));
}

#[test]
fn ant_goal_first_steps() {
    insta::assert_json_snapshot!(first_steps("ant-goal"));
}

#[test]
fn humanoid_dir_first_steps() {
    insta::assert_json_snapshot!(first_steps("humanoid-dir"));
}
