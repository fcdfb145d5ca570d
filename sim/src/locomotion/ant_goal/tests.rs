//! Ant-Goal's task table, observation, reward, reset and free-root state (docs/families.md §1.3).

use std::f64::consts::PI;

use super::*;
use crate::seeding::stream;
use crate::{Env, TaskFamily};

/// qpos of a constructed state: torso at (0.5, −0.3, 0.6), yawed by 0.4 rad and tilted, every
/// joint inside its range.
fn constructed_qpos() -> Vec<f64> {
    let (c, s) = (math::cos(0.2), math::sin(0.2));
    let q = [c, 0.1 * s, 0.0, s];
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut qpos = vec![0.5, -0.3, 0.6];
    qpos.extend(q.iter().map(|x| x / n));
    qpos.extend([0.1, 0.8, -0.2, -0.9, 0.3, -1.0, -0.1, 0.7]);
    qpos
}

#[test]
fn dims_and_task_table() {
    let f = AntGoal::default();
    assert_eq!((f.obs_dim(), f.action_dim(), f.horizon(), f.num_tasks()), (29, 8, 200, 40));
    assert!((f.dt().unwrap() - 0.05).abs() < 1e-15);
    for k in 0..NUM_TASKS {
        let [x, y] = f.goal(k);
        assert!(((x * x + y * y).sqrt() - 2.0).abs() < 1e-14, "task {k}: radius");
        let angle = math::atan2(y, x).rem_euclid(2.0 * PI);
        let expect = k as f64 * PI / 20.0;
        assert!((angle - expect).abs() < 1e-13 || (angle - expect).abs() > 2.0 * PI - 1e-13, "task {k}");
        assert_eq!(f.task_params(k)["goal"], vec![x, y]);
    }
    assert_eq!(f.goal(0), [2.0, 0.0]);
    let [x, y] = f.goal(10);
    assert!(x.abs() < 1e-15 && (y - 2.0).abs() < 1e-15);
    let [x, y] = f.goal(20);
    assert!((x + 2.0).abs() < 1e-15 && y.abs() < 1e-15);
    // The reference's interleaved split: tasks 2, 6, …, 38 (angles π/10 + kπ/5) are the test goals.
    assert_eq!(f.split().test, vec![2, 6, 10, 14, 18, 22, 26, 30, 34, 38]);
    assert_eq!(f.split().train.len(), 30);
}

#[test]
fn reference_settings() {
    let r = AntGoal::default().reference();
    assert_eq!(r.group, FamilyGroup::Locomotion);
    assert_eq!((r.eval.num_steps_per_eval, r.eval.num_exp_traj_eval, r.eval.max_path_length), (800, 2, 200));
    assert_eq!((r.idaq.candidates, r.idaq.exploration_trajectories), (5, 2));
    let text = r.meta_overrides.join("\n");
    for key in ["meta_batch = 10", "embedding_batch_size = 512", "num_train_steps_per_itr = 2000"] {
        assert!(text.contains(key), "{key}");
    }
}

#[test]
fn observation_is_qpos_and_qvel_in_mujoco_layout() {
    let f = AntGoal::default();
    let mut env = f.env(0);
    let qpos = constructed_qpos();
    let qvel: Vec<f64> = (0..14).map(|i| 0.2 * math::sin(i as f64 + 1.0)).collect();
    let obs = env.set_state(&qpos, &qvel);
    assert_eq!(obs.len(), 29);
    // rapier keeps f32 state: 1e-6 on positions and angles, 1e-5 on velocities.
    for (i, (o, q)) in obs[..15].iter().zip(&qpos).enumerate() {
        assert!((o - q).abs() < 1e-6, "qpos[{i}]: {o} vs {q}");
    }
    for (i, (o, v)) in obs[15..].iter().zip(&qvel).enumerate() {
        assert!((o - v).abs() < 1e-5, "qvel[{i}]: {o} vs {v}");
    }
    // The torso frame sits at qpos[0..3].
    let p = env.physics().xpos(1);
    assert!((p[0] - 0.5).abs() < 1e-6 && (p[1] + 0.3).abs() < 1e-6 && (p[2] - 0.6).abs() < 1e-6);
    // A welded leg body moves with the torso: front_left_leg's frame is the torso's.
    let leg = env.physics().model().body_id("front_left_leg").unwrap();
    let l = env.physics().xpos(leg);
    assert!((0..3).all(|i| (l[i] - p[i]).abs() < 1e-6), "{l:?} vs {p:?}");
}

#[test]
fn reward_on_hand_computed_states() {
    let f = AntGoal::default();
    let mut env = f.env(0); // goal (2, 0)
    let mut qpos = constructed_qpos();
    env.set_state(&qpos, &[0.0; 14]);
    let rules = f.rules(0);
    let action = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5];
    // L1 distance |0.5 − 2| + |−0.3 − 0| = 1.8; control 0.1 · 1.25 = 0.125.
    let (r, done) = rules.reward_and_termination(&qpos, env.physics(), &action);
    assert!((r + 1.925).abs() < 1e-6, "{r}");
    assert!(!done);
    // At a goal, with no action, the reward is 0.
    let goal = f.goal(10);
    qpos[0] = goal[0];
    qpos[1] = goal[1];
    env.set_state(&qpos, &[0.0; 14]);
    let (r, _) = AntGoalRules { goal, ..f.rules(0) }.reward_and_termination(&qpos, env.physics(), &[0.0; 8]);
    assert!(r.abs() < 1e-6, "{r}");
    // The behaviour metric recovers the distance from the reward.
    let metric = f.behaviour_metric().unwrap();
    let a32: Vec<f32> = action.iter().map(|&x| x as f32).collect();
    assert!(((metric.per_step)(-1.925, &a32) - 1.8).abs() < 1e-12);
}

#[test]
fn reset_noise_is_seeded_bounded_and_clamped() {
    let f = AntGoal::default();
    let (mut a, mut b) = (f.env(3), f.env(3));
    let oa = a.reset(&mut stream(1, &["reset"]));
    assert_eq!(oa, b.reset(&mut stream(1, &["reset"])));
    assert_ne!(oa, a.reset(&mut stream(2, &["reset"])));
    let model = robots::ant();
    let deg = PI / 180.0;
    let (mut norms, mut qvel_sq) = (Vec::new(), 0.0);
    for seed in 0..200 {
        let obs = a.reset(&mut stream(seed, &["reset"]));
        let qpos0 = model.qpos0();
        // The torso position and quaternion get U(−0.1, 0.1) each, unnormalised.
        for i in 0..7 {
            assert!((obs[i] - qpos0[i]).abs() <= 0.1 + 1e-6, "seed {seed} qpos[{i}]");
        }
        norms.push(obs[3..7].iter().map(|x| x * x).sum::<f64>().sqrt());
        // Hips: 0 ± 0.1, inside ±30°. Ankles: 0 ± 0.1 lies outside 30..70° (or its negative),
        // so the clamp puts them exactly on the nearer limit (docs/physics.md §2.3).
        for leg in 0..4 {
            let (hip, ankle) = (obs[7 + 2 * leg], obs[8 + 2 * leg]);
            assert!(hip.abs() <= 0.1 + 1e-6);
            assert!((ankle.abs() - 30.0 * deg).abs() < 1e-6, "seed {seed} ankle {leg}: {ankle}");
            assert_eq!(ankle > 0.0, leg == 0 || leg == 3);
        }
        qvel_sq += obs[15..].iter().map(|v| v * v).sum::<f64>();
    }
    assert!(norms.iter().any(|n| (n - 1.0).abs() > 1e-3), "the reset quaternion is not renormalised");
    // qvel ~ 0.1·N(0, 1): mean square 0.01 (200 × 14 draws: within 15 %).
    let ms = qvel_sq / (200.0 * 14.0);
    assert!((ms - 0.01).abs() < 0.0015, "{ms}");
}

#[test]
fn free_flight_follows_mujoco_free_joint_conventions() {
    // High in the air, nothing touches the floor: one env step of 0.05 s.
    let f = AntGoal::default();
    let mut env = f.env(0);
    let mut qpos = robots::ant().qpos0();
    qpos[2] = 3.0;
    let (ankle_lo, ankle_hi) = (30.0 * PI / 180.0, -30.0 * PI / 180.0);
    for (i, a) in [ankle_lo, ankle_hi, ankle_hi, ankle_lo].iter().enumerate() {
        qpos[8 + 2 * i] = *a;
    }
    // Linear velocity (1, 0, 0) in the world, angular velocity 1 rad/s about the body's z.
    let mut qvel = vec![0.0; 14];
    qvel[0] = 1.0;
    qvel[5] = 1.0;
    env.set_state(&qpos, &qvel);
    env.step(&[0.0; 8]);
    let (q, v) = (env.physics().qpos().to_vec(), env.physics().qvel().to_vec());
    // x moves by v·dt; z falls by g·dt²·(1 + … + 5) over 5 semi-implicit Euler substeps of 0.01.
    assert!((q[0] - 0.05).abs() < 1e-4, "x {}", q[0]);
    assert!((q[2] - (3.0 - 9.81 * 1e-4 * 15.0)).abs() < 1e-4, "z {}", q[2]);
    assert!((v[2] + 9.81 * 0.05).abs() < 1e-3, "vz {}", v[2]);
    // The yaw advances by ω·dt about z: quaternion (cos 0.025, 0, 0, sin 0.025); body-frame ω stays
    // about z. The feet swing out a little under the spin, so 1e-3.
    assert!((q[3] - math::cos(0.025)).abs() < 1e-3 && (q[6] - math::sin(0.025)).abs() < 1e-3, "{q:?}");
    assert!((v[5] - 1.0).abs() < 2e-2 && v[3].abs() < 1e-3 && v[4].abs() < 1e-3, "{v:?}");

    // Yawed by 90°, a body-frame spin about x is a world-frame spin about y: pitching turns the
    // torso's x axis (the world's y) … read back in the body frame, ω stays (1, 0, 0).
    let h = std::f64::consts::FRAC_1_SQRT_2;
    qpos[3..7].copy_from_slice(&[h, 0.0, 0.0, h]);
    let mut qvel = vec![0.0; 14];
    qvel[3] = 1.0;
    env.set_state(&qpos, &qvel);
    assert!((env.physics().qvel()[3] - 1.0).abs() < 1e-6 && env.physics().qvel()[4].abs() < 1e-6);
    env.step(&[0.0; 8]);
    let q = env.physics().qpos().to_vec();
    // q(t) = q0 ⊗ (cos(t/2), sin(t/2), 0, 0) with t = 0.05: its x and y parts are
    // h·sin(0.025) each (a world-frame rotation about y composed with the yaw).
    let s = h * math::sin(0.025);
    assert!((q[4] - s).abs() < 2e-3 && (q[5] - s).abs() < 2e-3, "{q:?}");
}

#[test]
fn set_state_keeps_the_given_quaternion_until_the_next_step() {
    let mut env = AntGoal::default().env(0);
    let mut qpos = robots::ant().qpos0();
    qpos[3..7].copy_from_slice(&[1.05, 0.08, -0.03, 0.02]);
    let obs = env.set_state(&qpos, &[0.0; 14]);
    assert_eq!(&obs[3..7], &qpos[3..7]);
    env.step(&[0.0; 8]);
    let n: f64 = env.physics().qpos()[3..7].iter().map(|x| x * x).sum();
    assert!((n - 1.0).abs() < 1e-6, "normalised after a step: {n}");
}

#[test]
fn rest_pose_after_one_second_of_zero_action() {
    let mut env = AntGoal::default().env(0);
    let model = robots::ant();
    env.set_state(&model.qpos0(), &[0.0; 14]);
    for _ in 0..20 {
        env.step(&[0.0; 8]);
    }
    let (q, v) = (env.physics().qpos(), env.physics().qvel());
    // The ant lands from 0.75 m with its ankles clamped to ±30° and rests on its four feet: the
    // torso stays near the origin, upright, well above the floor and below its start.
    assert!(q[0].abs() < 0.05 && q[1].abs() < 0.05, "{q:?}");
    assert!(q[2] > 0.25 && q[2] < 0.7, "height {}", q[2]);
    assert!(q[3] > 0.99, "upright: {q:?}");
    assert!(v.iter().all(|x| x.abs() < 1.0), "{v:?}");
}
