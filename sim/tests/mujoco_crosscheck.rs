//! rapier vs MuJoCo on the same descriptions (issue 5, "Cross-check tests"): exact where the math
//! is engine-free, statistical where the dynamics are chaotic. Each tolerance is written next to
//! its check. Needs `--features mujoco` and the venv of `scripts/setup-mujoco.sh`; without the
//! venv every test prints why and passes.
#![cfg(feature = "mujoco")]

use std::f64::consts::PI;

use omrl_kernels::math;
use omrl_sim::Env;
use omrl_sim::locomotion::rand_params::Robot;
use omrl_sim::locomotion::{Backend, CheetahVel, LocoEnv, Profile, RandParams};
use omrl_sim::model::inertia::compile_inertials;
use omrl_sim::model::mujoco_sim::{MujocoSim, mujoco_version};
use omrl_sim::model::robots;
use omrl_sim::seeding::stream;
use rand::Rng;

/// Whether MuJoCo loads; prints the reason to skip otherwise.
fn mujoco_ready() -> bool {
    match mujoco_version() {
        Ok(_) => true,
        Err(why) => {
            eprintln!("skipping the MuJoCo cross-check: {why} (run scripts/setup-mujoco.sh)");
            false
        }
    }
}

/// The rapier profiles whose dynamics are cross-checked against MuJoCo.
const PROFILES: [Profile; 2] = [Profile::Reference, Profile::Fast];

/// (name, env) for task `task` of each family on `backend`.
fn envs(backend: Backend, task: usize) -> Vec<(&'static str, LocoEnv)> {
    vec![
        ("cheetah-vel", CheetahVel::new(backend).env(task)),
        ("hopper", RandParams::new(Robot::Hopper, backend).env(task)),
        ("walker", RandParams::new(Robot::Walker, backend).env(task)),
    ]
}

/// Runs `measure` on task `task` of every family on MuJoCo and on each of [`PROFILES`], prints
/// both results and hands them to `check(family, profile, rapier, mujoco)`.
fn crosscheck<T: std::fmt::Debug>(
    task: usize,
    measure: impl Fn(&mut LocoEnv) -> T,
    check: impl Fn(&str, Profile, &T, &T),
) {
    let mujoco: Vec<T> = envs(Backend::Mujoco, task).into_iter().map(|(_, mut e)| measure(&mut e)).collect();
    for profile in PROFILES {
        for ((name, mut env), m) in envs(Backend::Rapier(profile), task).into_iter().zip(&mujoco) {
            let r = measure(&mut env);
            eprintln!("{name}: rapier-{} {r:.4?}\n{name}: MuJoCo {m:.4?}", profile.name());
            check(name, profile, &r, m);
        }
    }
}

fn steps_per_second(env: &LocoEnv) -> usize {
    (1.0 / env.physics().model().dt()).round() as usize
}

#[test]
fn compiled_masses_and_inertias_equal() {
    if !mujoco_ready() {
        return;
    }
    for m in [robots::half_cheetah(), robots::hopper(), robots::walker2d()] {
        let (mass, inertia) = MujocoSim::compiled_inertia(&m).unwrap();
        let ours = compile_inertials(&m);
        // Same formulas in f64: agreement to rounding (relative 1e-9).
        for (b, o) in ours.iter().enumerate() {
            assert!((o.mass - mass[b]).abs() <= 1e-9 * mass[b].max(1e-9), "{} body {b} mass", m.name);
            for (a, e) in o.inertia.iter().zip(inertia[b]) {
                assert!((a - e).abs() <= 1e-9 * e.max(1e-9), "{} body {b} inertia {a} vs {e}", m.name);
            }
        }
    }
}

#[test]
fn observations_and_rewards_from_identical_states_equal() {
    if !mujoco_ready() {
        return;
    }
    let rapier = envs(Backend::Rapier(Profile::Reference), 5);
    for ((name, mut r), (_, mut m)) in rapier.into_iter().zip(envs(Backend::Mujoco, 5)) {
        let nv = r.physics().model().nv();
        let qpos: Vec<f64> = r
            .physics()
            .model()
            .qpos0()
            .iter()
            .enumerate()
            .map(|(i, q)| q + 0.02 * (i as f64 - 2.0))
            .collect();
        let qvel: Vec<f64> = (0..nv).map(|i| 0.3 * math::sin(i as f64)).collect();
        let (or, om) = (r.set_state(&qpos, &qvel), m.set_state(&qpos, &qvel));
        // rapier keeps state in f32: 1e-5 covers its rounding of positions up to ~2 m.
        for (i, (a, b)) in or.iter().zip(&om).enumerate() {
            assert!((a - b).abs() < 1e-5, "{name} obs[{i}]: rapier {a} vs MuJoCo {b}");
        }
        let mut before = r.physics().qpos().to_vec();
        before[0] -= 0.03;
        let action = vec![0.4; r.action_dim()];
        let (rr, tr) = r.rules().reward_and_termination(&before, r.physics(), &action);
        let (rm, tm) = m.rules().reward_and_termination(&before, m.physics(), &action);
        // Δx/dt amplifies the f32 position error by 1/dt ≤ 62.5: 1e-4.
        assert!((rr - rm).abs() < 1e-4 && tr == tm, "{name}: reward {rr} vs {rm}, done {tr} vs {tm}");
    }
}

#[test]
fn rest_pose_after_one_second_of_zero_action() {
    if !mujoco_ready() {
        return;
    }
    let rest = |env: &mut LocoEnv| {
        let model = env.physics().model().clone();
        env.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
        for _ in 0..steps_per_second(env) {
            env.step(&vec![0.0; model.motors.len()]);
        }
        env.physics().qpos().to_vec()
    };
    crosscheck(0, rest, |name, profile, qr, qm| {
        // Both profiles share these tolerances (measured values in locomotion-env-speed.md).
        // Height within 2 cm on every robot: MuJoCo's soft contacts sink 5–10 mm deeper (measured
        // ≤ 9.7 mm on reference and fast alike).
        assert!((qr[1] - qm[1]).abs() < 0.02, "{name} {profile:?} height {} vs {}", qr[1], qm[1]);
        // The cheetah rests on its springs: pitch within 0.03 rad and joints within 0.06 rad
        // (measured reference 8 / 35 mrad, fast 4 / 19 mrad: fast sits a little higher, closer to
        // MuJoCo). Hopper and walker stand straight with knees at their 0 limit, an unstable
        // equilibrium: MuJoCo's soft limits and contacts let it buckle (walker pitch −0.30 rad at
        // 1 s) while rapier's hard limits keep it standing (reference −0.01, fast −0.05), so their
        // angles are printed above, not compared.
        if name == "cheetah-vel" {
            assert!((qr[2] - qm[2]).abs() < 0.03, "{name} {profile:?} pitch {} vs {}", qr[2], qm[2]);
            for j in 3..qr.len() {
                assert!((qr[j] - qm[j]).abs() < 0.06, "{name} {profile:?} joint {j}: {} vs {}", qr[j], qm[j]);
            }
        }
    });
}

/// Mean normalised joint position `(q − lo)/(hi − lo)` per limited joint, and episodes ended by
/// termination, over `steps` seeded random-action steps with resets.
fn occupancy(env: &mut LocoEnv, steps: usize) -> (Vec<f64>, usize) {
    let model = env.physics().model().clone();
    let ranges: Vec<(usize, [f64; 2])> =
        model.joints().enumerate().filter_map(|(d, (_, j))| j.range.map(|r| (d, r))).collect();
    let mut rng = stream(11, &["occupancy"]);
    let mut sums = vec![0.0; ranges.len()];
    let mut terminations = 0;
    env.reset(&mut rng);
    for _ in 0..steps {
        let a: Vec<f64> = (0..env.action_dim()).map(|_| rng.random_range(-1.0..=1.0)).collect();
        let s = env.step(&a);
        for (sum, (d, [lo, hi])) in sums.iter_mut().zip(&ranges) {
            *sum += (env.physics().qpos()[*d] - lo) / (hi - lo);
        }
        terminations += usize::from(s.terminated);
        if s.terminated || s.truncated {
            env.reset(&mut rng);
        }
    }
    (sums.iter().map(|s| s / steps as f64).collect(), terminations)
}

#[test]
fn joint_range_occupancy_and_early_termination_rate() {
    if !mujoco_ready() {
        return;
    }
    crosscheck(
        9,
        |env| occupancy(env, 3000),
        |name, profile, (or, tr), (om, tm)| {
            // Mean position within 0.12 of the range per joint on both profiles (random actions
            // mostly saturate joints; stiffer rapier limits shift the means a little): measured
            // ≤ 0.039 on reference, ≤ 0.063 on fast (walker joint 2; cheetah joint 5 0.050).
            for (j, (a, b)) in or.iter().zip(om).enumerate() {
                assert!((a - b).abs() < 0.12, "{name} {profile:?} joint {j}: {a:.3} vs {b:.3}");
            }
            // Terminations per 3000 steps within a factor 1.5 on both profiles (episode lengths
            // of 6–12 steps, so the counts are in the hundreds; measured ratios ≤ 1.11 reference,
            // ≤ 1.08 fast); the cheetah never terminates.
            let (tr, tm) = (*tr as f64, *tm as f64);
            assert!(tr <= 1.5 * tm + 1.0 && tm <= 1.5 * tr + 1.0, "{name} {profile:?}: {tr} vs {tm}");
        },
    );
}

#[test]
fn open_loop_gait_return_over_one_second() {
    if !mujoco_ready() {
        return;
    }
    // (return, env steps until termination or 1 s) of a fixed sine gait from rest.
    let gait = |env: &mut LocoEnv| {
        let model = env.physics().model().clone();
        env.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
        let (mut ret, mut steps) = (0.0, 0);
        while steps < steps_per_second(env) {
            let t = steps as f64 * model.dt();
            let a: Vec<f64> =
                (0..model.motors.len()).map(|j| math::sin(2.0 * PI * 1.5 * t + j as f64 * 1.3)).collect();
            let s = env.step(&a);
            ret += s.reward;
            steps += 1;
            if s.terminated {
                break;
            }
        }
        (ret, steps)
    };
    crosscheck(0, gait, |name, profile, &(rr, nr), &(rm, nm)| {
        // Hopper and walker fall within the second: the fall comes within one env step of
        // MuJoCo's on both profiles (measured hopper 18 vs 19 on both, walker 6 vs 6 reference,
        // 5 vs 6 fast); the cheetah runs all 20 steps.
        assert!(nr.abs_diff(nm) <= 1, "{name} {profile:?}: {nr} vs {nm} steps");
        // Chaotic after ~0.3 s on both engines (docs/physics.md §2.3): agree within 35 % of the larger
        // magnitude, or 3 reward units, on both profiles. Measured ≤ 7 % on reference; ≤ 9.1 % on
        // fast except the walker (1.25 vs 2.13, 41 %: it falls one 16 ms step earlier, losing
        // one alive bonus), which the 3-unit floor (three steps of alive bonus) admits.
        let tol = (0.35 * rr.abs().max(rm.abs())).max(3.0);
        assert!((rr - rm).abs() < tol, "{name} {profile:?}: return {rr} vs {rm}");
    });
}
