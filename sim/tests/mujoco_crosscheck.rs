//! rapier vs MuJoCo on the same descriptions (issue 5, "Cross-check tests"): exact where the math
//! is engine-free, statistical where the dynamics are chaotic. Each tolerance is written next to
//! its check. Needs `--features mujoco` and the venv of `scripts/setup-mujoco.sh`; without the
//! venv every test prints why and passes.
#![cfg(feature = "mujoco")]

use std::f64::consts::PI;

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

/// (name, rapier env, MuJoCo env) for task `task` of each family.
fn pairs(task: usize) -> Vec<(&'static str, LocoEnv, LocoEnv)> {
    let r = Backend::Rapier(Profile::Reference);
    vec![
        ("cheetah-vel", CheetahVel::new(r).env(task), CheetahVel::new(Backend::Mujoco).env(task)),
        (
            "hopper",
            RandParams::new(Robot::Hopper, r).env(task),
            RandParams::new(Robot::Hopper, Backend::Mujoco).env(task),
        ),
        (
            "walker",
            RandParams::new(Robot::Walker, r).env(task),
            RandParams::new(Robot::Walker, Backend::Mujoco).env(task),
        ),
    ]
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
    for (name, mut r, mut m) in pairs(5) {
        let nv = r.physics().model().nv();
        let qpos: Vec<f64> = r
            .physics()
            .model()
            .qpos0()
            .iter()
            .enumerate()
            .map(|(i, q)| q + 0.02 * (i as f64 - 2.0))
            .collect();
        let qvel: Vec<f64> = (0..nv).map(|i| 0.3 * (i as f64).sin()).collect();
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
    for (name, mut r, mut m) in pairs(0) {
        let model = r.physics().model().clone();
        for env in [&mut r, &mut m] {
            env.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
            for _ in 0..steps_per_second(env) {
                env.step(&vec![0.0; model.motors.len()]);
            }
        }
        let (qr, qm) = (r.physics().qpos(), m.physics().qpos());
        eprintln!("{name} rest @1s: rapier {qr:.4?}\n{name} rest @1s: MuJoCo {qm:.4?}");
        // Height within 2 cm on every robot (MuJoCo's soft contacts sink 5–10 mm deeper).
        assert!((qr[1] - qm[1]).abs() < 0.02, "{name} height {} vs {}", qr[1], qm[1]);
        // The cheetah rests on its springs: pitch within 0.03 rad and joints within 0.06 rad
        // (physics.md §2.3 found 8 mm / 8 mrad). Hopper and walker stand straight with knees at
        // their 0 limit, an unstable equilibrium: MuJoCo's soft limits and contacts let it buckle
        // (walker pitch −0.30 rad at 1 s) while rapier's hard limits keep it standing, so their
        // angles are printed above, not compared.
        if name == "cheetah-vel" {
            assert!((qr[2] - qm[2]).abs() < 0.03, "{name} pitch {} vs {}", qr[2], qm[2]);
            for j in 3..qr.len() {
                assert!((qr[j] - qm[j]).abs() < 0.06, "{name} joint {j}: {} vs {}", qr[j], qm[j]);
            }
        }
    }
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
    for (name, mut r, mut m) in pairs(9) {
        let (or, tr) = occupancy(&mut r, 3000);
        let (om, tm) = occupancy(&mut m, 3000);
        eprintln!(
            "{name}: occupancy rapier {or:.3?} ({tr} terminations)\n{name}: occupancy MuJoCo {om:.3?} ({tm})"
        );
        // Mean position within 0.12 of the range per joint (random actions mostly saturate
        // joints; stiffer rapier limits shift the means a little).
        for (j, (a, b)) in or.iter().zip(&om).enumerate() {
            assert!((a - b).abs() < 0.12, "{name} joint {j}: {a:.3} vs {b:.3}");
        }
        // Terminations per 3000 steps within a factor 1.5 (episode lengths of 6–12 steps, so the
        // counts are in the hundreds); the cheetah never terminates.
        assert!(
            tr as f64 <= 1.5 * tm as f64 + 1.0 && tm as f64 <= 1.5 * tr as f64 + 1.0,
            "{name}: {tr} vs {tm}"
        );
    }
}

#[test]
fn open_loop_gait_return_over_one_second() {
    if !mujoco_ready() {
        return;
    }
    for (name, mut r, mut m) in pairs(0) {
        let model = r.physics().model().clone();
        let mut returns = [0.0; 2];
        for (ret, env) in returns.iter_mut().zip([&mut r, &mut m]) {
            env.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
            for k in 0..steps_per_second(env) {
                let t = k as f64 * model.dt();
                let a: Vec<f64> =
                    (0..model.motors.len()).map(|j| (2.0 * PI * 1.5 * t + j as f64 * 1.3).sin()).collect();
                let s = env.step(&a);
                *ret += s.reward;
                if s.terminated {
                    break;
                }
            }
        }
        eprintln!("{name}: 1 s gait return rapier {:.3} MuJoCo {:.3}", returns[0], returns[1]);
        // Chaotic after ~0.3 s on both engines (physics.md §2.3): agree within 35 % of the larger
        // magnitude, or 3 reward units.
        let tol = (0.35 * returns[0].abs().max(returns[1].abs())).max(3.0);
        assert!((returns[0] - returns[1]).abs() < tol, "{name}: {returns:?}");
    }
}
