//! Snapshots of the first steps of a seeded random-action rollout of each locomotion family
//! (issue 5), at full precision: rapier runs with `enhanced-determinism` and omrl's own code uses
//! portable math, so the values are the same bits on every machine (docs/determinism.md).

use omrl_sim::family_by_name;
use omrl_sim::locomotion::speed::rollout;
use omrl_sim::seeding::stream;
use rand::Rng;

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

/// What a `-contacts` family adds to its reference family on the same rollout (docs/families.md
/// §1.3, §1.4), for the first `steps` steps, past the landing (the ant drops onto its feet in
/// about 5 steps, the humanoid in 9): each step's contact cost (the reward it lowers) and the
/// observation entries from `shared` on.
fn contact_steps(name: &str, shared: usize, steps: usize) -> serde_json::Value {
    let reference = name.strip_suffix("-contacts").expect("a -contacts family");
    let mut envs = [name, reference].map(|n| family_by_name(n).expect("registered").make_env(7));
    let [a, b] = &mut envs;
    a.reset(&mut stream(2024, &["contact-steps", "reset"]));
    b.reset(&mut stream(2024, &["contact-steps", "reset"]));
    let mut actions = stream(2024, &["contact-steps", "actions"]);
    let rows = (0..steps).map(|t| {
        let action: Vec<f64> = (0..a.action_dim()).map(|_| actions.random_range(-1.0..=1.0)).collect();
        let (s, z) = (a.step(&action), b.step(&action));
        assert_eq!(s.obs[..shared], z.obs[..shared], "{name}: only the contact entries differ");
        serde_json::json!({ "t": t, "cost": z.reward - s.reward, "contacts": s.obs[shared..] })
    });
    serde_json::Value::Array(rows.collect())
}

#[test]
fn ant_goal_contacts_contact_costs() {
    insta::assert_json_snapshot!(contact_steps("ant-goal-contacts", 29, 12));
}

#[test]
fn humanoid_dir_contacts_cfrc_ext() {
    insta::assert_json_snapshot!(contact_steps("humanoid-dir-contacts", 292, 12));
}
