//! Snapshots of the first steps of a seeded random-action rollout of each locomotion family
//! (issue 5). Values are rounded to 6 significant digits; rapier runs with
//! `enhanced-determinism`, so they are the same on every machine of this kind.

use omrl_sim::family_by_name;
use omrl_sim::locomotion::speed::rollout;

fn sig6(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(5 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

fn first_steps(name: &str) -> serde_json::Value {
    let family = family_by_name(name).expect("registered");
    let rows = rollout(family.as_ref(), 7, 2024, Some(5));
    serde_json::Value::Array(
        rows.iter()
            .map(|r| {
                serde_json::json!({
                    "t": r.t,
                    "obs": r.obs.iter().map(|&x| sig6(x)).collect::<Vec<_>>(),
                    "action": r.action.iter().map(|&x| sig6(x)).collect::<Vec<_>>(),
                    "reward": sig6(r.reward),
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
