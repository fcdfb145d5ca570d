#![allow(clippy::disallowed_methods)] // hand-computed references and inputs, compared within a tolerance
use super::*;
use crate::seeding::stream;
use crate::{Env, TaskFamily};

fn fixture() -> serde_json::Value {
    serde_json::from_str(include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fixtures/rand_params_numpy.json"
    )))
    .expect("fixture parses")
}

fn as_f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

/// numpy's `np.array(b) ** x` and Rust's `powf` may differ in the last bit (numpy ≥ 1.22 uses
/// SVML on AVX-512); the uniforms themselves are bit-exact (see `mt19937` tests).
fn assert_close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= 4.0 * f64::EPSILON * w.abs(), "{what}[{i}]: {g:e} vs numpy {w:e}");
    }
}

#[test]
fn task_multipliers_equal_numpy_legacy_draws() {
    let fx = fixture();
    for robot in [Robot::Hopper, Robot::Walker] {
        let key = match robot {
            Robot::Hopper => "hopper",
            Robot::Walker => "walker",
        };
        let model = robot.model();
        let ms = sample_multipliers(&model, NUM_TASKS, TASK_SEED);
        for (k, t) in fx[key]["tasks"].as_object().expect("tasks").iter() {
            let m = &ms[k.parse::<usize>().expect("index")];
            assert_close(&m.body_mass, &as_f64s(&t["body_mass"]), "body_mass");
            assert_close(&flatten(&m.body_inertia), &as_f64s(&t["body_inertia"]), "body_inertia");
            assert_close(&m.dof_damping, &as_f64s(&t["dof_damping"]), "dof_damping");
            assert_close(&flatten(&m.geom_friction), &as_f64s(&t["geom_friction"]), "geom_friction");
        }
        let sum: f64 = ms
            .iter()
            .map(|m| {
                m.body_mass.iter().sum::<f64>()
                    + flatten(&m.body_inertia).iter().sum::<f64>()
                    + m.dof_damping.iter().sum::<f64>()
                    + flatten(&m.geom_friction).iter().sum::<f64>()
            })
            .sum();
        let want = fx[key]["sum_of_all_multipliers"].as_f64().expect("sum");
        assert!((sum - want).abs() < 1e-11 * want, "{key}: {sum} vs {want}");
    }
}

#[test]
fn multipliers_stay_in_the_log_uniform_range() {
    let f = RandParams::walker();
    let nominal = PhysParams::nominal(f.model());
    for t in 0..NUM_TASKS {
        let p = f.params(t);
        for (a, b) in p.body_mass.iter().zip(&nominal.body_mass).skip(1) {
            assert!((1.5f64.powi(-3)..=1.5f64.powi(3)).contains(&(a / b)));
        }
        for (a, b) in p.dof_damping.iter().zip(&nominal.dof_damping).skip(3) {
            assert!((1.3f64.powi(-3)..=1.3f64.powi(3)).contains(&(a / b)));
        }
        assert_eq!(p.body_mass[0], 0.0);
    }
    let tp = f.task_params(7);
    assert_eq!((tp["body_inertia"].len(), tp["geom_friction"].len(), tp["dof_damping"].len()), (24, 24, 9));
}

#[test]
fn dims() {
    for (f, obs, act) in [(RandParams::hopper(), 11, 3), (RandParams::walker(), 17, 6)] {
        assert_eq!((f.obs_dim(), f.action_dim(), f.horizon(), f.num_tasks()), (obs, act, 200, 40));
        assert!((f.dt().unwrap() - 0.016).abs() < 1e-15);
        let mut env = f.env(0);
        let o = env.reset(&mut stream(0, &["reset"]));
        assert_eq!(o.len(), obs);
        assert_eq!(env.step(&vec![0.0; act]).obs.len(), obs);
    }
}

#[test]
fn observation_clips_velocities_and_reward_counts_forward_progress() {
    let f = RandParams::hopper();
    let mut env = f.env(0);
    let qpos = [0.5, 1.2, 0.05, -0.3, -0.2, 0.1];
    let qvel = [12.0, -0.5, 0.1, -30.0, 2.0, 0.0];
    let obs = env.set_state(&qpos, &qvel);
    assert!((obs[0] - 1.2).abs() < 1e-6 && (obs[4] - 0.1).abs() < 1e-6);
    assert_eq!(obs[5], 10.0);
    assert_eq!(obs[8], -10.0);
    let rules = RandParamsRules { robot: Robot::Hopper, dt: 0.016 };
    let before = [0.5 - 0.016, 1.2, 0.0, 0.0, 0.0, 0.0];
    let (r, done) = rules.reward_and_termination(&before, env.physics(), &[1.0, -1.0, 0.0]);
    assert!((r - (1.0 + 1.0 - 2e-3)).abs() < 1e-6, "{r}");
    assert!(!done);
}

#[test]
fn termination_rules_follow_the_reference() {
    let h = Robot::Hopper;
    let ok = [0.0, 1.25, 0.0, 0.0, 0.0, 0.0];
    let zero = [0.0; 6];
    assert!(h.healthy(&ok, &zero));
    assert!(!h.healthy(&[0.0, 0.69, 0.0, 0.0, 0.0, 0.0], &zero));
    assert!(!h.healthy(&[0.0, 1.25, 0.21, 0.0, 0.0, 0.0], &zero));
    assert!(!h.healthy(&ok, &[0.0, 0.0, 0.0, 100.0, 0.0, 0.0]));
    // x and height (state[0..2]) are exempt from the |s| < 100 rule; every velocity is not.
    assert!(h.healthy(&[150.0, 1.25, 0.0, 0.0, 0.0, 0.0], &zero));
    assert!(!h.healthy(&ok, &[150.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert!(!h.healthy(&ok, &[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]));
    let w = Robot::Walker;
    let z9 = [0.0; 9];
    let mut q = [0.0, 1.25, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!(w.healthy(&q, &z9));
    q[1] = 0.79;
    assert!(!w.healthy(&q, &z9));
    q[1] = 2.01;
    assert!(!w.healthy(&q, &z9));
    q[1] = 1.0;
    q[2] = -1.01;
    assert!(!w.healthy(&q, &z9));
    q[2] = 0.99;
    assert!(w.healthy(&q, &z9));
}

#[test]
fn randomised_mass_reaches_the_rapier_world() {
    // A heavier task falls the same way but the nominal and a randomised task must differ.
    let f = RandParams::hopper();
    let mut a = f.env(0);
    let mut b = f.env(1);
    a.reset(&mut stream(0, &["r"]));
    b.reset(&mut stream(0, &["r"]));
    for _ in 0..20 {
        a.step(&[0.3, -0.2, 0.1]);
        b.step(&[0.3, -0.2, 0.1]);
    }
    assert_ne!(a.physics().qpos(), b.physics().qpos());
}
