//! Cross-family checks of the locomotion envs: stability under randomised dynamics and
//! bit-identical replays (issue 5, "Tests and measurements").

use std::sync::Arc;

use rand::Rng;

use super::rand_params::{Robot, apply_multipliers, sample_multipliers};
use super::{AntGoal, CheetahVel, HumanoidDir, LocoEnv, Profile, RandParams, make_physics};
use crate::model::{PhysParams, robots};
use crate::seeding::stream;
use crate::{Env, TaskFamily};

/// Cheetah-vel envs with rand-params-style multipliers on the cheetah's own arrays, so its
/// dynamics are randomised too.
fn randomised_cheetahs(profile: Profile) -> Vec<LocoEnv> {
    let model = Arc::new(robots::half_cheetah());
    let nominal = PhysParams::nominal(&model);
    let family = CheetahVel::new(profile);
    sample_multipliers(&model, 3, 99)
        .iter()
        .enumerate()
        .map(|(task, m)| {
            let physics = make_physics(&model, &apply_multipliers(&nominal, m), profile.into());
            let template = family.env(task);
            LocoEnv::new(physics, template.rules(), super::HORIZON)
        })
        .collect()
}

/// 10k random-action env steps spread over `envs`, resetting on done: no NaN, and the largest
/// |qvel| seen (unclipped) stays below `max_speed`.
fn assert_stable(name: &str, envs: &mut [LocoEnv], max_speed: f64) {
    assert_stable_for(name, envs, max_speed, 10_000);
}

/// [`assert_stable`] over `steps` steps.
fn assert_stable_for(name: &str, envs: &mut [LocoEnv], max_speed: f64, steps: usize) {
    let mut rng = stream(7, &["stability", name]);
    let per_env = steps / envs.len();
    let mut fastest = 0.0f64;
    for env in envs.iter_mut() {
        env.reset(&mut rng);
        for _ in 0..per_env {
            let a: Vec<f64> = (0..env.action_dim()).map(|_| rng.random_range(-1.0..=1.0)).collect();
            let s = env.step(&a);
            let p = env.physics();
            assert!(
                s.obs.iter().chain(p.qpos()).chain(p.qvel()).all(|x| x.is_finite()),
                "{name}: non-finite state"
            );
            fastest = p.qvel().iter().fold(fastest, |m, v| m.max(v.abs()));
            if s.terminated || s.truncated {
                env.reset(&mut rng);
            }
        }
    }
    assert!(fastest < max_speed, "{name}: |qvel| reached {fastest}");
}

// Bounds: docs/physics.md §2.3 saw max |qvel| 9.5–85 in 10k flailing steps without health resets
// (MuJoCo's nominal walker: 65). The walker's joints have armature 0.01 (hopper: 1), so a foot
// whose mass and inertia drew ×0.3 spins past 100 rad/s for an instant under its gear-100 motor
// before the joint limit stops it (seen: 108–117); 200 still catches any blow-up.
#[test]
fn cheetah_is_stable_with_randomised_dynamics() {
    assert_stable("cheetah", &mut randomised_cheetahs(Profile::Reference), 100.0);
}

#[test]
fn hopper_is_stable_across_tasks() {
    let f = RandParams::hopper();
    let mut envs: Vec<LocoEnv> = [0, 13, 27, 39].iter().map(|&t| f.env(t)).collect();
    assert_stable("hopper", &mut envs, 100.0);
}

#[test]
fn walker_is_stable_across_tasks() {
    let f = RandParams::walker();
    let mut envs: Vec<LocoEnv> = [0, 13, 27, 39].iter().map(|&t| f.env(t)).collect();
    assert_stable("walker", &mut envs, 200.0);
}

// The ant: a free root, welded leg bodies, 0.91 kg under gear-150 motors. The feasibility study
// saw |qvel| up to 17 in 10k flailing steps (docs/physics.md §2.3).
#[test]
fn ant_is_stable_across_tasks() {
    let f = AntGoal::default();
    let mut envs: Vec<LocoEnv> = [0, 13, 27, 39].iter().map(|&t| f.env(t)).collect();
    assert_stable("ant", &mut envs, 100.0);
}

/// 100k steps on both profiles (about 1.5 min in a debug build on a loaded machine;
/// `cargo test -- --ignored`).
#[test]
#[ignore = "long: 100k ant steps per profile"]
fn ant_is_stable_over_100k_steps() {
    for profile in [Profile::Reference, Profile::Fast] {
        let f = AntGoal::new(profile);
        let mut envs: Vec<LocoEnv> = [1, 11, 21, 31].iter().map(|&t| f.env(t)).collect();
        assert_stable_for(&format!("ant-long-{}", profile.name()), &mut envs, 100.0, 100_000);
    }
}

/// 10k random-action steps of the humanoid that keep going after a fall (reset only at the
/// 200-step limit), so most of them flail on the floor with many self- and floor contacts: no
/// NaN, and |qvel| below 100 (the feasibility study saw 34, docs/physics.md §2.3). Returns the
/// largest |qvel| and the number of steps spent below the healthy height.
fn humanoid_flailing(profile: Profile, steps: usize) -> (f64, usize) {
    let f = HumanoidDir::new(profile);
    let mut env = f.env(17);
    let mut rng = stream(7, &["stability", "humanoid", profile.name()]);
    env.reset(&mut rng);
    let (mut fastest, mut fallen) = (0.0f64, 0);
    for _ in 0..steps {
        let a: Vec<f64> = (0..17).map(|_| rng.random_range(-1.0..=1.0)).collect();
        let s = env.step(&a);
        let p = env.physics();
        assert!(s.obs.iter().chain(p.qpos()).chain(p.qvel()).all(|x| x.is_finite()), "non-finite state");
        fastest = p.qvel().iter().fold(fastest, |m, v| m.max(v.abs()));
        fallen += usize::from(s.terminated);
        if s.truncated {
            env.reset(&mut rng);
        }
    }
    assert!(fastest < 100.0, "humanoid {profile:?}: |qvel| reached {fastest}");
    eprintln!("humanoid {}: max |qvel| {fastest:.1}, {fallen} of {steps} steps fallen", profile.name());
    (fastest, fallen)
}

#[test]
fn humanoid_is_stable_flailing_on_the_floor() {
    let (fastest, fallen) = humanoid_flailing(Profile::Reference, 10_000);
    // It does fall and stay down: most steps are spent below 1 m.
    assert!(fallen > 5_000, "{fallen} steps fallen, |qvel| ≤ {fastest}");
    let f = HumanoidDir::default();
    let mut envs: Vec<LocoEnv> = [0, 13, 27, 39].iter().map(|&t| f.env(t)).collect();
    assert_stable("humanoid", &mut envs, 100.0);
}

#[test]
fn fast_profile_is_stable() {
    humanoid_flailing(Profile::Fast, 4_000);
    assert_stable("cheetah-fast", &mut randomised_cheetahs(Profile::Fast), 100.0);
    let f = RandParams::new(Robot::Walker, Profile::Fast);
    assert_stable("walker-fast", &mut [f.env(5), f.env(30)], 200.0);
    let f = AntGoal::new(Profile::Fast);
    assert_stable("ant-fast", &mut [f.env(7), f.env(33)], 100.0);
}

/// Every bit of every observation of a seeded rollout.
fn trace(family: &dyn TaskFamily, task: usize) -> Vec<u64> {
    let mut env = family.make_env(task);
    let mut rng = stream(3, &["replay"]);
    let mut bits: Vec<u64> = env.reset(&mut rng).iter().map(|x| x.to_bits()).collect();
    for _ in 0..150 {
        let a: Vec<f64> = (0..env.action_dim()).map(|_| rng.random_range(-1.0..=1.0)).collect();
        let s = env.step(&a);
        bits.extend(s.obs.iter().chain([&s.reward]).map(|x| x.to_bits()));
        if s.terminated || s.truncated {
            bits.extend(env.reset(&mut rng).iter().map(|x| x.to_bits()));
        }
    }
    bits
}

#[test]
fn replays_are_bit_identical_and_clones_continue_identically() {
    let fams: [Box<dyn TaskFamily>; 5] = [
        Box::new(CheetahVel::default()),
        Box::new(RandParams::hopper()),
        Box::new(RandParams::walker()),
        Box::new(AntGoal::default()),
        Box::new(HumanoidDir::default()),
    ];
    for f in &fams {
        assert_eq!(trace(f.as_ref(), 11), trace(f.as_ref(), 11), "{}", f.name());
    }
    let mut env = RandParams::walker().env(4);
    env.reset(&mut stream(0, &["clone"]));
    for _ in 0..5 {
        env.step(&[0.5, -0.5, 0.2, 0.1, 0.0, -0.3]);
    }
    let mut twin = env.clone_box();
    for _ in 0..20 {
        let a = [0.2, 0.4, -0.6, 0.8, -1.0, 0.1];
        assert_eq!(env.step(&a), twin.step(&a));
    }
    let mut env = AntGoal::default().env(4);
    env.reset(&mut stream(0, &["clone"]));
    for _ in 0..5 {
        env.step(&[0.5, -0.5, 0.2, 0.1, 0.0, -0.3, 0.9, -0.9]);
    }
    let mut twin = env.clone_box();
    for _ in 0..20 {
        let a = [0.2, 0.4, -0.6, 0.8, -1.0, 0.1, 0.3, -0.7];
        assert_eq!(env.step(&a), twin.step(&a));
    }
    let mut env = HumanoidDir::default().env(4);
    env.reset(&mut stream(0, &["clone"]));
    for _ in 0..5 {
        env.step(&[0.5; 17]);
    }
    let mut twin = env.clone_box();
    for i in 0..20 {
        let a: Vec<f64> = (0..17).map(|j| ((i * 17 + j) as f64 * 0.61).fract() * 2.0 - 1.0).collect();
        assert_eq!(env.step(&a), twin.step(&a));
    }
}

/// The behaviour metric read back from rewards and actions: a cheetah left at rest (zero action)
/// has `|v − v*| ≈ v*` (task 39: v* = 3), an unpowered hopper or walker barely moves, an unpowered
/// ant stays at its distance from the goal, and random actions give finite values with
/// `|v − v*| ≥ 0` and distances ≥ 0.
#[test]
fn behaviour_metrics_follow_the_reward() {
    let families: Vec<Box<dyn TaskFamily>> = vec![
        Box::new(CheetahVel::default()),
        Box::new(RandParams::hopper()),
        Box::new(RandParams::walker()),
        Box::new(AntGoal::default()),
        Box::new(HumanoidDir::default()),
    ];
    for family in &families {
        let metric = family.behaviour_metric().expect("locomotion families have a metric");
        let mut env = family.make_env(39);
        let mut rng = stream(3, &["metric", family.name()]);
        let mean_at_rest = {
            env.reset(&mut rng);
            let zero = vec![0.0f64; env.action_dim()];
            let values: Vec<f64> =
                (0..20).map(|_| (metric.per_step)(env.step(&zero).reward, &vec![0.0; zero.len()])).collect();
            values[10..].iter().sum::<f64>() / 10.0
        };
        env.reset(&mut rng);
        for _ in 0..50 {
            let a: Vec<f64> = (0..env.action_dim()).map(|_| rng.random_range(-1.0..=1.0)).collect();
            let step = env.step(&a);
            let v = (metric.per_step)(step.reward, &a.iter().map(|&x| x as f32).collect::<Vec<_>>());
            assert!(
                v.is_finite() && (!["cheetah-vel", "ant-goal"].contains(&family.name()) || v >= -1e-9),
                "{}: {v}",
                family.name()
            );
            if step.terminated || step.truncated {
                env.reset(&mut rng);
            }
        }
        // Left alone, the cheetah settles (|v| < 0.1) and the hopper tips over slowly (−0.14 m/s);
        // the ant stays within its reset noise of the origin, at L1 distance
        // 2·(|cos 39π/20| + |sin 39π/20|) = 2.2883 from task 39's goal.
        let (expected, tolerance) = match family.name() {
            "cheetah-vel" => (3.0, 0.1),
            "ant-goal" => (2.2883, 0.25),
            _ => (0.0, 0.3),
        };
        assert!((mean_at_rest - expected).abs() < tolerance, "{}: {mean_at_rest} at rest", family.name());
    }
}
