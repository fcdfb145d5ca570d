//! Humanoid-Dir's task table, observation, reward, termination and reset (docs/families.md §1.4).
#![allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance

use std::f64::consts::PI;

use super::*;
use crate::model::kinematics;
use crate::seeding::stream;
use crate::{Env, TaskFamily};

#[test]
fn dims_and_task_table() {
    let f = HumanoidDir::default();
    assert_eq!((f.obs_dim(), f.action_dim(), f.horizon(), f.num_tasks()), (376, 17, 200, 40));
    assert!((f.dt().unwrap() - 0.015).abs() < 1e-15);
    for k in 0..NUM_TASKS {
        assert!((f.direction(k) - k as f64 * PI / 20.0).abs() < 1e-14, "task {k}");
        assert_eq!(f.task_params(k)["direction"], vec![f.direction(k)]);
    }
    assert_eq!(f.direction(0), 0.0);
    let [x, y] = f.rules(10).direction;
    assert!(x.abs() < 1e-15 && (y - 1.0).abs() < 1e-15);
    assert_eq!(f.split().test, vec![2, 6, 10, 14, 18, 22, 26, 30, 34, 38]);
    // The env's action box is the motors' [−0.4, 0.4]: an agent action of 1 is a control of 0.4.
    let env = f.env(0);
    assert_eq!(env.action_dim(), 17);
}

#[test]
fn reference_settings() {
    let r = HumanoidDir::default().reference();
    assert_eq!(r.group, FamilyGroup::Locomotion);
    assert_eq!((r.eval.num_steps_per_eval, r.eval.num_exp_traj_eval, r.eval.max_path_length), (600, 2, 200));
    assert_eq!((r.idaq.candidates, r.idaq.exploration_trajectories), (5, 2));
    assert!(r.meta_overrides.join("\n").contains("csro.club_loss_weight = 50.0"));
}

#[test]
fn observation_layout() {
    let f = HumanoidDir::default();
    let mut env = f.env(3);
    let model = robots::humanoid();
    let mut qpos = model.qpos0();
    qpos[0] = 0.7;
    qpos[2] = 1.3;
    qpos[model.qpos_of("right_knee").unwrap()] = -0.5;
    let qvel: Vec<f64> = (0..23).map(|i| 0.1 * math::sin(i as f64)).collect();
    let obs = env.set_state(&qpos, &qvel);
    assert_eq!(obs.len(), 376);
    // The left knee (at 0, outside its range) is clamped onto −2°.
    let qpos = crate::model::physics::clamp_to_limits(&model, &qpos);
    // qpos[2:] then qvel, to rapier's f32 precision.
    assert!(obs[..22].iter().zip(&qpos[2..]).all(|(o, q)| (o - q).abs() < 1e-6), "{:?}", &obs[..22]);
    assert!(obs[22..45].iter().zip(&qvel).all(|(o, v)| (o - v).abs() < 1e-5));
    // cinert: 14 rows of 10, the world's zeros; the masses sum to the robot's.
    let cinert = &obs[45..185];
    assert!(cinert[..10].iter().all(|&x| x == 0.0));
    let mass: f64 = (1..14).map(|b| cinert[10 * b + 9]).sum();
    let total: f64 = compile_inertials(&model).iter().map(|i| i.mass).sum();
    assert!((mass - total).abs() < 1e-12);
    // cvel: the world's row zeros, the torso's ω is qvel[3..6] rotated to the world (identity here).
    let cvel = &obs[185..269];
    assert!(cvel[..6].iter().all(|&x| x == 0.0));
    assert!((0..3).all(|a| (cvel[6 + a] - qvel[3 + a]).abs() < 1e-5));
    // No control yet: qfrc_actuator and cfrc_ext are zeros.
    assert!(obs[269..].iter().all(|&x| x == 0.0));
    // After a step, qfrc_actuator is gear · ctrl on each motor's DOF: abdomen_y (motor 0) is
    // DOF 7, gear 100; an agent action of 0.5 is a control of 0.2.
    let mut a = vec![0.0; 17];
    a[0] = 0.5;
    a[5] = -1.0; // right_hip_y, gear 300, DOF 11
    let s = env.step(&a);
    let qfrc = &s.obs[269..292];
    assert!((qfrc[7] - 20.0).abs() < 1e-12 && (qfrc[11] + 120.0).abs() < 1e-12, "{qfrc:?}");
    assert!(qfrc.iter().enumerate().all(|(i, &x)| [7, 11].contains(&i) || x == 0.0));
    assert!(s.obs[292..].iter().all(|&x| x == 0.0));
}

#[test]
fn reward_and_termination_on_hand_cases() {
    let f = HumanoidDir::default();
    let model = robots::humanoid();
    let mut env = f.env(10); // θ = π/2: along +y
    let qpos = model.qpos0();
    env.set_state(&qpos, &[0.0; 23]);
    let rules = f.rules(10);
    // Moving the whole body by (0.3, 0.02) moves the centre of mass by the same: along +y that is
    // 0.02 m in one step, 0.25 · 0.02 / 0.003 = 1.6667.
    let mut before = env.physics().qpos().to_vec();
    before[0] -= 0.3;
    before[1] -= 0.02;
    let action = [0.4; 17];
    let (r, done) = rules.reward_and_termination(&before, env.physics(), &action);
    let expect = 0.25 * 0.02 / 0.003 - 0.1 * 17.0 * 0.16 + 5.0;
    assert!((r - expect).abs() < 1e-5, "{r} vs {expect}");
    assert!(!done);
    // A pure rotation about the centre of mass leaves it in place: the alive bonus alone.
    let c = rules.mass_center(&model, env.physics().qpos());
    let (r, _) = rules.reward_and_termination(env.physics().qpos(), env.physics(), &[0.0; 17]);
    assert!((r - 5.0).abs() < 1e-12 && (c[2] - 1.0).abs() < 0.5, "{r} {c:?}");
    // The torso height decides termination: below 1 or above 2.
    for (z, expect) in [(0.99, true), (1.01, false), (1.99, false), (2.01, true)] {
        let mut q = qpos.clone();
        q[2] = z;
        env.set_state(&q, &[0.0; 23]);
        let (_, done) = rules.reward_and_termination(&q, env.physics(), &[0.0; 17]);
        assert_eq!(done, expect, "z {z}");
    }
    // The behaviour metric recovers the speed along the direction.
    let metric = f.behaviour_metric().unwrap();
    let a = [1.0f32; 17];
    let r = 1.25 * 2.0 - 0.1 * 17.0 * 0.16 + 5.0;
    assert!(((metric.per_step)(r, &a) - 2.0).abs() < 1e-12);
}

#[test]
fn reset_noise_is_seeded_small_and_clamped() {
    let f = HumanoidDir::default();
    let model = robots::humanoid();
    let (mut a, mut b) = (f.env(1), f.env(1));
    let oa = a.reset(&mut stream(1, &["reset"]));
    assert_eq!(oa, b.reset(&mut stream(1, &["reset"])));
    assert_ne!(oa, a.reset(&mut stream(2, &["reset"])));
    let knees = [model.qpos_of("right_knee").unwrap(), model.qpos_of("left_knee").unwrap()];
    for seed in 0..50 {
        let obs = a.reset(&mut stream(seed, &["reset"]));
        let qpos0 = model.qpos0();
        // obs[i] is qpos[i + 2]; the knees start on their −2° limit (0 ± 0.01 lies outside).
        for i in 2..24 {
            let o = obs[i - 2];
            if knees.contains(&i) {
                assert!((o + 2.0 * PI / 180.0).abs() < 1e-6, "seed {seed} knee {o}");
            } else {
                assert!((o - qpos0[i]).abs() <= 0.01 + 1e-6, "seed {seed} qpos[{i}] {o}");
            }
        }
        assert!(obs[22..45].iter().all(|v| v.abs() <= 0.01 + 1e-6));
        let s = a.step(&[0.0; 17]);
        assert!(!s.terminated);
    }
}

#[test]
fn cinert_and_cvel_in_the_observation_match_the_kinematics_of_the_state() {
    let f = HumanoidDir::default();
    let mut env = f.env(0);
    env.reset(&mut stream(4, &["reset"]));
    for _ in 0..10 {
        env.step(&[0.3; 17]);
    }
    let p = env.physics();
    let model = p.model();
    let ins = compile_inertials(model);
    let k = kinematics::forward(model, &ins, p.qpos());
    let com = kinematics::subtree_com(model, &ins, &k);
    let obs = f.rules(0).observe(p);
    let ci: Vec<f64> = kinematics::cinert(model, &ins, &k, &com).into_iter().flatten().collect();
    let cv: Vec<f64> = kinematics::cvel(model, &k, p.qvel(), &com).into_iter().flatten().collect();
    assert_eq!(&obs[45..185], ci.as_slice());
    assert_eq!(&obs[185..269], cv.as_slice());
    // The rapier body frames agree with the kinematics of rapier's own qpos (f32 rounding).
    for b in 1..model.nbody() {
        let x = p.xpos(b);
        assert!((0..3).all(|a| (x[a] - k.xpos[b][a]).abs() < 1e-5), "body {b}: {x:?} vs {:?}", k.xpos[b]);
    }
}

#[test]
fn stands_briefly_then_falls_under_zero_action() {
    // From the model pose (knees on their −2° limit) the unpowered humanoid sags and falls: it
    // stays healthy for the first 0.15 s and terminates well within the 200 steps.
    let f = HumanoidDir::default();
    let mut env = f.env(0);
    let model = robots::humanoid();
    env.set_state(&model.qpos0(), &[0.0; 23]);
    let mut fell = None;
    for t in 0..200 {
        let s = env.step(&[0.0; 17]);
        assert!(s.obs.iter().all(|x| x.is_finite()));
        if s.terminated {
            fell = Some(t);
            break;
        }
    }
    let t = fell.expect("the unpowered humanoid falls");
    assert!((10..150).contains(&t), "fell at step {t}");
}
