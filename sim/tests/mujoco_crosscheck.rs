//! rapier vs MuJoCo on the same descriptions (issue 5, "Cross-check tests"): exact where the math
//! is engine-free, statistical where the dynamics are chaotic. Each tolerance is written next to
//! its check. Needs `--features mujoco` and the venv of `scripts/setup-mujoco.sh`; without the
//! venv every test prints why and passes.
#![cfg(feature = "mujoco")]

use std::f64::consts::PI;
use std::sync::Arc;

use omrl_kernels::math;
use omrl_sim::Env;
use omrl_sim::locomotion::rand_params::Robot;
use omrl_sim::locomotion::{
    AntGoal, Backend, CheetahVel, ContactForces, HumanoidDir, LocoEnv, Profile, RandParams,
};
use omrl_sim::model::inertia::compile_inertials;
use omrl_sim::model::mujoco_sim::{MujocoSim, mujoco_version};
use omrl_sim::model::robots;
use omrl_sim::model::{PhysParams, Physics, kinematics};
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
    for m in [robots::half_cheetah(), robots::hopper(), robots::walker2d(), robots::ant(), robots::humanoid()]
    {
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
        // ≤ 9.7 mm on reference, ≤ 5.6 mm on fast).
        assert!((qr[1] - qm[1]).abs() < 0.02, "{name} {profile:?} height {} vs {}", qr[1], qm[1]);
        // The cheetah rests on its springs: pitch within 0.03 rad and joints within 0.06 rad
        // (measured reference 8 / 35 mrad, fast 2 / 14 mrad: fast sits a little higher, closer to
        // MuJoCo). Hopper and walker stand straight with knees at their 0 limit, an unstable
        // equilibrium: MuJoCo's soft limits and contacts let it buckle (walker pitch −0.30 rad at
        // 1 s) while rapier's hard limits keep it standing (reference −0.01; fast −0.19, already
        // leaning), so their angles are printed above, not compared.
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
    // (qpos address, range): the address equals the joint index on planar robots, not under a
    // free root.
    let ranges: Vec<(usize, [f64; 2])> =
        model.joint_addresses().filter_map(|a| a.joint.range.map(|r| (a.qpos, r))).collect();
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
            // ≤ 0.039 on reference, ≤ 0.088 on fast (cheetah joint 5: 0.416 vs 0.504; walker
            // joint 2 0.057).
            for (j, (a, b)) in or.iter().zip(om).enumerate() {
                assert!((a - b).abs() < 0.12, "{name} {profile:?} joint {j}: {a:.3} vs {b:.3}");
            }
            // Terminations per 3000 steps within a factor 1.5 on both profiles (episode lengths
            // of 6–12 steps, so the counts are in the hundreds; measured ratios ≤ 1.11 reference,
            // ≤ 1.02 fast); the cheetah never terminates.
            let (tr, tm) = (*tr as f64, *tm as f64);
            assert!(tr <= 1.5 * tm + 1.0 && tm <= 1.5 * tr + 1.0, "{name} {profile:?}: {tr} vs {tm}");
        },
    );
}

/// (return, env steps until termination or 1 s) of a fixed sine gait from rest: motor `j` at
/// `sin(2π·1.5·t + 1.3·j)`.
fn gait(env: &mut LocoEnv) -> (f64, usize) {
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
}

#[test]
fn open_loop_gait_return_over_one_second() {
    if !mujoco_ready() {
        return;
    }
    crosscheck(0, gait, |name, profile, &(rr, nr), &(rm, nm)| {
        // Hopper and walker fall within the second: the fall comes within one env step of
        // MuJoCo's on both profiles (measured hopper 18 vs 19 on both, walker 6 vs 6 reference,
        // 5 vs 6 fast); the cheetah runs all 20 steps.
        assert!(nr.abs_diff(nm) <= 1, "{name} {profile:?}: {nr} vs {nm} steps");
        // Chaotic after ~0.3 s on both engines (docs/physics.md §2.3): agree within 35 % of the larger
        // magnitude, or 3 reward units, on both profiles. Measured ≤ 7 % on reference; ≤ 11.3 %
        // on fast (the cheetah) except the walker (0.75 vs 2.13: it falls one 16 ms step earlier,
        // losing one alive bonus), which the 3-unit floor (three steps of alive bonus) admits.
        let tol = (0.35 * rr.abs().max(rm.abs())).max(3.0);
        assert!((rr - rm).abs() < tol, "{name} {profile:?}: return {rr} vs {rm}");
    });
}

/// The ant (free root, welded legs) on MuJoCo and on one rapier profile, task `task`.
fn ants(task: usize, profile: Profile) -> (LocoEnv, LocoEnv) {
    (AntGoal::new(profile).env(task), AntGoal::new(Backend::Mujoco).env(task))
}

#[test]
fn ant_observations_and_rewards_from_identical_states_equal() {
    if !mujoco_ready() {
        return;
    }
    let (mut r, mut m) = ants(7, Profile::Reference);
    // A tilted, yawed, moving torso away from the origin, every joint inside its range, and an
    // unnormalised quaternion (a reset's): MuJoCo reports it as given until it steps.
    let mut qpos = vec![0.4, -0.7, 0.62, 0.97, 0.08, -0.05, 0.21];
    qpos.extend([0.2, 0.9, -0.3, -0.8, 0.1, -1.1, -0.4, 0.6]);
    let qvel: Vec<f64> = (0..14).map(|i| 0.3 * math::sin(i as f64 + 0.5)).collect();
    let (or, om) = (r.set_state(&qpos, &qvel), m.set_state(&qpos, &qvel));
    // f32 state in rapier: 1e-5 (positions up to ~1 m, velocities up to 0.3 rad/s and m/s).
    for (i, (a, b)) in or.iter().zip(&om).enumerate() {
        assert!((a - b).abs() < 1e-5, "ant obs[{i}]: rapier {a} vs MuJoCo {b}");
    }
    // The torso frame and a welded leg body's frame (its position reads the torso's).
    for body in [1, 2, 4] {
        let (a, b) = (r.physics().xpos(body), m.physics().xpos(body));
        assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-5), "ant xpos[{body}]: {a:?} vs {b:?}");
    }
    let action = vec![0.4; 8];
    let before = r.physics().qpos().to_vec();
    let (rr, tr) = r.rules().reward_and_termination(&before, r.physics(), &action);
    let (rm, tm) = m.rules().reward_and_termination(&before, m.physics(), &action);
    // The reward reads positions only: 1e-5.
    assert!((rr - rm).abs() < 1e-5 && !tr && !tm, "ant reward {rr} vs {rm}");
}

#[test]
fn ant_rest_pose_after_one_second_of_zero_action() {
    if !mujoco_ready() {
        return;
    }
    let rest = |env: &mut LocoEnv| {
        let model = env.physics().model().clone();
        // The model pose, ankles clamped onto their ±30° limits (as every reset does).
        env.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
        for _ in 0..steps_per_second(env) {
            env.step(&[0.0; 8]);
        }
        env.physics().qpos().to_vec()
    };
    let qm = rest(&mut ants(0, Profile::Reference).1);
    for profile in PROFILES {
        let qr = rest(&mut ants(0, profile).0);
        eprintln!("ant: rapier-{} {qr:.4?}\nant: MuJoCo {qm:.4?}", profile.name());
        // Height within 3 cm: the ant lands from 0.75 m on feet splayed at the ankle limits and
        // MuJoCo's soft contacts and limits hold it higher (measured 0.3626 reference, 0.3628
        // fast, MuJoCo 0.3825; docs/physics.md §2.3).
        assert!((qr[2] - qm[2]).abs() < 0.03, "ant {profile:?} height {} vs {}", qr[2], qm[2]);
        // It lands upright near the start on both: xy within 3 cm (measured ≤ 5 mm reference,
        // 10 mm fast: rapier's solver order breaks the symmetry a little), w of the quaternion
        // above 0.9998 (tilt and yaw below 0.02 rad; measured w ≥ 0.9999).
        assert!(qr[0].abs() < 0.03 && qr[1].abs() < 0.03 && qm[0].abs() < 0.03 && qm[1].abs() < 0.03);
        assert!(qr[3] > 0.9998 && qm[3] > 0.9998, "ant {profile:?} orientation");
        // Joints within 0.05 rad (measured ≤ 0.004 reference, ≤ 0.022 fast: the hips stay near 0
        // and the ankles rest on their limits on both engines).
        for j in 7..15 {
            assert!((qr[j] - qm[j]).abs() < 0.05, "ant {profile:?} joint {j}: {} vs {}", qr[j], qm[j]);
        }
    }
}

/// A humanoid state away from the model pose: torso moved, tilted, yawed and moving, every joint
/// inside its range and moving, the quaternion unnormalised (as a reset leaves it).
fn humanoid_state() -> (Vec<f64>, Vec<f64>) {
    let m = robots::humanoid();
    let mut qpos = vec![0.3, -0.2, 1.25, 0.95, 0.1, -0.2, 0.15];
    for (i, (_, j)) in m.joints().skip(1).enumerate() {
        let [lo, hi] = j.range.unwrap();
        qpos.push(lo + (hi - lo) * (0.2 + 0.6 * ((i as f64) * 0.37).fract()));
    }
    let qvel = (0..m.nv()).map(|i| 0.5 * math::sin(1.7 * i as f64 + 0.3)).collect();
    (qpos, qvel)
}

#[test]
fn humanoid_cinert_cvel_and_com_equal_mujocos_from_identical_states() {
    if !mujoco_ready() {
        return;
    }
    let model = Arc::new(robots::humanoid());
    let ins = compile_inertials(&model);
    let mut mj = MujocoSim::new(model.clone(), &PhysParams::nominal(&model)).unwrap();
    let (qpos, qvel) = humanoid_state();
    mj.set_state(&qpos, &qvel);
    // omrl's kinematics of MuJoCo's own state against MuJoCo's mj_forward: the same formulas in
    // f64, 1e-10 absolute (values up to ~10).
    let k = kinematics::forward(&model, &ins, mj.qpos());
    let com = kinematics::subtree_com(&model, &ins, &k);
    let ours = |rows: Vec<Vec<f64>>| rows.into_iter().flatten().collect::<Vec<f64>>();
    let checks = [
        ("xpos", ours(k.xpos.iter().map(|x| x.to_vec()).collect())),
        ("xipos", ours(k.xipos.iter().map(|x| x.to_vec()).collect())),
        ("subtree_com", ours(com.iter().map(|x| x.to_vec()).collect())),
        ("cinert", ours(kinematics::cinert(&model, &ins, &k, &com).iter().map(|r| r.to_vec()).collect())),
        ("cvel", ours(kinematics::cvel(&model, &k, mj.qvel(), &com).iter().map(|r| r.to_vec()).collect())),
    ];
    for (name, ours) in checks {
        let theirs = mj.data(name).unwrap();
        assert_eq!(ours.len(), theirs.len(), "{name}");
        for (i, (a, b)) in ours.iter().zip(&theirs).enumerate() {
            assert!((a - b).abs() < 1e-10, "{name}[{i}]: omrl {a} vs MuJoCo {b}");
        }
    }
    // qfrc_actuator after a step is gear · ctrl on each motor's DOF; cfrc_ext stays zero in
    // MuJoCo 4 too (mj_step does not run mj_rnePostConstraint without sensors that need it).
    let ctrl: Vec<f64> = (0..17).map(|i| 0.5 * math::sin(i as f64)).collect();
    mj.step(&ctrl);
    let qfrc = mj.data("qfrc_actuator").unwrap();
    let dofs = model.motor_dofs();
    for (i, q) in qfrc.iter().enumerate() {
        let expect = dofs
            .iter()
            .position(|&d| d == i)
            .map_or(0.0, |a| model.motors[a].gear * ctrl[a].clamp(-0.4, 0.4));
        assert!((q - expect).abs() < 1e-12, "qfrc_actuator[{i}]: {q} vs {expect}");
    }
    let cfrc = mj.data("cfrc_ext").unwrap();
    eprintln!(
        "humanoid: MuJoCo max |cfrc_ext| after a step {}",
        cfrc.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    );
}

#[test]
fn humanoid_observations_and_rewards_from_identical_states_equal() {
    if !mujoco_ready() {
        return;
    }
    let (r_fam, m_fam) = (HumanoidDir::new(Profile::Reference), HumanoidDir::new(Backend::Mujoco));
    let (mut r, mut m) = (r_fam.env(13), m_fam.env(13));
    let (qpos, qvel) = humanoid_state();
    let (or, om) = (r.set_state(&qpos, &qvel), m.set_state(&qpos, &qvel));
    assert_eq!((or.len(), om.len()), (376, 376));
    // rapier's f32 state, amplified in cinert/cvel by masses up to 8 kg and lever arms up to
    // 1 m: 1e-4.
    for (i, (a, b)) in or.iter().zip(&om).enumerate() {
        assert!((a - b).abs() < 1e-4, "humanoid obs[{i}]: rapier {a} vs MuJoCo {b}");
    }
    let action = vec![0.3; 17];
    let mut before = r.physics().qpos().to_vec();
    before[0] -= 0.01;
    let (rr, tr) = r.rules().reward_and_termination(&before, r.physics(), &action);
    let (rm, tm) = m.rules().reward_and_termination(&before, m.physics(), &action);
    // The velocity term divides a centre-of-mass shift by 0.003: 1e-3.
    assert!((rr - rm).abs() < 1e-3 && tr == tm, "humanoid reward {rr} vs {rm}, done {tr} vs {tm}");
}

#[test]
fn humanoid_fall_under_zero_action() {
    if !mujoco_ready() {
        return;
    }
    // (torso height after 0.3 s, env step of the fall) from the clamped model pose.
    let fall = |env: &mut LocoEnv| {
        let model = env.physics().model().clone();
        env.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
        let (mut z20, mut fell) = (0.0, None);
        for t in 0..200usize {
            let s = env.step(&[0.0; 17]);
            if t == 19 {
                z20 = env.physics().qpos()[2];
            }
            if s.terminated {
                fell = Some(t);
                break;
            }
        }
        (z20, fell)
    };
    let (zm, fm) = fall(&mut HumanoidDir::new(Backend::Mujoco).env(0));
    for profile in PROFILES {
        let (zr, fr) = fall(&mut HumanoidDir::new(profile).env(0));
        eprintln!(
            "humanoid: rapier-{} z(0.3 s) {zr:.4}, fall step {fr:?}; MuJoCo {zm:.4}, {fm:?}",
            profile.name()
        );
        // Both sag from 1.4 m on knees held at their −2° limit and fall within the episode: the
        // fall within 5 env steps of MuJoCo's and the height after 0.3 s within 2 cm (measured:
        // the 42nd step on reference as on MuJoCo, the 41st on fast; heights 1.2809 reference,
        // 1.2794 fast, MuJoCo 1.2821).
        let (fr, fm) = (fr.expect("rapier falls"), fm.expect("MuJoCo falls"));
        assert!(fr.abs_diff(fm) <= 5, "humanoid {profile:?}: fall {fr} vs {fm}");
        assert!((zr - zm).abs() < 0.02, "humanoid {profile:?}: z {zr} vs {zm}");
    }
}

#[test]
fn humanoid_joint_range_occupancy_and_fall_rate() {
    if !mujoco_ready() {
        return;
    }
    let (om, tm) = occupancy(&mut HumanoidDir::new(Backend::Mujoco).env(9), 3000);
    for profile in PROFILES {
        let (or, tr) = occupancy(&mut HumanoidDir::new(profile).env(9), 3000);
        eprintln!("humanoid: rapier-{} falls {tr}, MuJoCo {tm}", profile.name());
        let gaps: Vec<f64> = or.iter().zip(&om).map(|(a, b)| (a - b).abs()).collect();
        eprintln!("humanoid: rapier-{} occupancy gaps {gaps:.3?}", profile.name());
        // Mean joint positions within 0.08 of the range (measured ≤ 0.030 reference, ≤ 0.015
        // fast) and falls per 3000 steps within a factor 1.5, as for the planar walkers
        // (measured 127 reference, 121 fast, MuJoCo 120: episodes of about 24 steps).
        for (j, (a, b)) in or.iter().zip(&om).enumerate() {
            assert!((a - b).abs() < 0.08, "humanoid {profile:?} joint {j}: {a:.3} vs {b:.3}");
        }
        let (tr, tm) = (tr as f64, tm as f64);
        assert!(tr <= 1.5 * tm + 1.0 && tm <= 1.5 * tr + 1.0, "humanoid {profile:?}: {tr} vs {tm}");
    }
}

#[test]
fn ant_joint_range_occupancy_and_open_loop_gait() {
    if !mujoco_ready() {
        return;
    }
    let (om, _) = occupancy(&mut ants(9, Profile::Reference).1, 3000);
    let (gm, _) = gait(&mut ants(0, Profile::Reference).1);
    for profile in PROFILES {
        let (or, tr) = occupancy(&mut ants(9, profile).0, 3000);
        let gaps: Vec<f64> = or.iter().zip(&om).map(|(a, b)| (a - b).abs()).collect();
        eprintln!("ant: rapier-{} occupancy gaps {gaps:.3?}", profile.name());
        assert_eq!(tr, 0, "the ant has no termination");
        // Mean joint positions within 0.03 of the range (measured ≤ 0.009 reference, ≤ 0.016
        // fast): random actions at gear 150 drive the hips and ankles onto their limits alike.
        for (j, gap) in gaps.iter().enumerate() {
            assert!(*gap < 0.03, "ant {profile:?} joint {j}: {:.3} vs {:.3}", or[j], om[j]);
        }
        let (gr, _) = gait(&mut ants(0, profile).0);
        eprintln!("ant: rapier-{} gait return {gr:.4}, MuJoCo {gm:.4}", profile.name());
        // The saturating sine makes the ant hop, chaotic on both engines after a few steps (where
        // the torso is after 1 s differs by 0.4–0.6 m), so the return over the second is
        // compared: within 10 % (measured 2.7 % reference, 3.0 % fast; −45.8 and −48.5 vs −47.1).
        assert!((gr - gm).abs() < 0.1 * gm.abs(), "ant {profile:?}: gait return {gr} vs {gm}");
    }
}

#[test]
fn humanoid_open_loop_gait() {
    if !mujoco_ready() {
        return;
    }
    let (rm, nm) = gait(&mut HumanoidDir::new(Backend::Mujoco).env(0));
    for profile in PROFILES {
        let (rr, nr) = gait(&mut HumanoidDir::new(profile).env(0));
        eprintln!(
            "humanoid: rapier-{} gait return {rr:.4} over {nr} steps; MuJoCo {rm:.4} over {nm}",
            profile.name()
        );
        // The gait topples it within half a second: the fall within 5 env steps of MuJoCo's and
        // the return (mostly the alive bonus, so one step less is 4 %) within 15 % (measured:
        // 23 steps reference, 22 fast, 24 MuJoCo; returns 114.2 reference, 107.0 fast vs 118.7).
        assert!(nr.abs_diff(nm) <= 5, "humanoid {profile:?}: fall {nr} vs {nm}");
        assert!((rr - rm).abs() < 0.15 * rm.abs(), "humanoid {profile:?}: return {rr} vs {rm}");
    }
}

/// Per body, the mean vertical contact force over `steps` zero-action env steps, and the mean of
/// `Σ cfrc_ext²` (the humanoid's impact term before its weight) and of the ant's contact cost term
/// `Σ clip(cfrc_ext, −1, 1)²`.
fn mean_contacts(env: &mut LocoEnv, steps: usize) -> (Vec<f64>, f64, f64) {
    let model = env.physics().model().clone();
    let inertials = compile_inertials(&model);
    let mut fz = vec![0.0; model.nbody()];
    let (mut squares, mut clipped) = (0.0, 0.0);
    for _ in 0..steps {
        env.step(&vec![0.0; model.motors.len()]);
        let wrenches = env.physics().contact_wrenches();
        let cfrc = ContactForces::Computed.cfrc_ext(env.physics(), &inertials).expect("computed");
        for (b, w) in wrenches.iter().enumerate() {
            fz[b] += w[5] / steps as f64;
        }
        squares += cfrc.iter().flatten().map(|x| x * x).sum::<f64>() / steps as f64;
        clipped +=
            cfrc.iter().flatten().map(|x| x.clamp(-1.0, 1.0)).map(|c| c * c).sum::<f64>() / steps as f64;
    }
    (fz, squares, clipped)
}

#[test]
fn mujocos_cfrc_ext_convention_is_reproduced_from_its_contact_wrenches() {
    if !mujoco_ready() {
        return;
    }
    for model in [robots::ant(), robots::humanoid()] {
        let model = Arc::new(model);
        let mut sim = MujocoSim::new(model.clone(), &PhysParams::nominal(&model)).unwrap();
        sim.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
        for _ in 0..10 {
            sim.step(&vec![0.0; model.motors.len()]);
        }
        let wrenches = sim.contact_wrenches();
        let (theirs, com) = (sim.data("cfrc_ext").unwrap(), sim.data("subtree_com").unwrap());
        // MuJoCo's subtree_com is the one of the last step's start, which its cfrc_ext is about
        // (the rules take the state's own, 1e-6 away relative in a fall).
        let com: Vec<[f64; 3]> = com.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        let ours = kinematics::com_based(&model, &com, &wrenches);
        assert!(theirs.iter().any(|&x| x != 0.0), "{}: some contact after 10 steps", model.name);
        // Back from the origin to the subtree centre of mass MuJoCo took them about: to rounding.
        for (i, (a, b)) in ours.iter().flatten().zip(&theirs).enumerate() {
            assert!((a - b).abs() < 1e-9 * (1.0 + b.abs()), "{} cfrc_ext[{i}]: {a} vs {b}", model.name);
        }
    }
}

#[test]
fn contact_forces_agree_with_mujocos_where_the_contacts_are_at_rest() {
    if !mujoco_ready() {
        return;
    }
    // The ant settled for 1 s from the model pose, then averaged over 2 s.
    let settled_ant = |backend: Backend| {
        let mut env = AntGoal::with_contact_forces(backend, ContactForces::Computed).env(0);
        let model = env.physics().model().clone();
        env.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
        let second = steps_per_second(&env);
        mean_contacts(&mut env, second);
        mean_contacts(&mut env, 2 * second)
    };
    // The humanoid drops 9 env steps onto its feet from the model pose and lands at step 9: the
    // mean over steps 12–19, once the landing has passed, while its knees give way.
    let landed_humanoid = |backend: Backend| {
        let mut env = HumanoidDir::with_contact_forces(backend, ContactForces::Computed).env(0);
        let model = env.physics().model().clone();
        env.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
        mean_contacts(&mut env, 12);
        mean_contacts(&mut env, 8)
    };
    let (ant_m, human_m) = (settled_ant(Backend::Mujoco), landed_humanoid(Backend::Mujoco));
    let weight: f64 = ant_m.0.iter().sum();
    for profile in PROFILES {
        let (fz, _, clipped) = settled_ant(profile.into());
        eprintln!("ant: rapier-{} foot loads {fz:.3?}, cost term {clipped:.3}", profile.name());
        eprintln!("ant: MuJoCo foot loads {:.3?}, cost term {:.3}", ant_m.0, ant_m.2);
        // The four feet carry the weight on both engines: in total within 1 % (measured 0.01 %),
        // per foot within 10 % of the weight (measured ≤ 1.4 % reference, 2.0 % fast: rapier's
        // solver order loads one diagonal pair a little more).
        assert!((fz.iter().sum::<f64>() - weight).abs() < 0.01 * weight, "ant {profile:?}: {fz:?}");
        for (b, (a, m)) in fz.iter().zip(&ant_m.0).enumerate() {
            assert!((a - m).abs() < 0.1 * weight, "ant {profile:?} body {b}: {a} vs {m} N");
        }
        // The contact cost is not the same: each foot's load (2.2 N) and its torques about the
        // centre of mass saturate the clip on both (12 of MuJoCo's 12.0), but at rest friction is
        // statically indeterminate, and rapier's rigid contacts keep the tangential forces of
        // the landing (≈ 1–2 N per foot, the legs pushing outward) where MuJoCo's soft contacts
        // relax them to zero: measured 19.8 reference, 19.5 fast. At most the 12 friction entries
        // (fx, fy, τz per foot) more.
        assert!(
            clipped >= ant_m.2 - 0.5 && clipped <= ant_m.2 + 12.0,
            "ant {profile:?}: {clipped} vs {}",
            ant_m.2
        );
        let (fz, _, _) = landed_humanoid(profile.into());
        let (total, total_m) = (fz.iter().sum::<f64>(), human_m.0.iter().sum::<f64>());
        eprintln!("humanoid: rapier-{} support {total:.1} N, MuJoCo {total_m:.1} N", profile.name());
        // Its two feet hold it up after the landing alike: within 25 % (measured 393 N on both
        // profiles vs 330 N, MuJoCo's feet still rebounding from its softer landing). The landing
        // itself is not compared: rapier's rigid contact stops the feet in one physics step
        // (14 kN in that step) where MuJoCo's soft contact spreads it over several (4.1 kN,
        // 1.7 kN, …), so the impact cost at a landing depends on the engine (docs/physics.md §2.5).
        assert!((total - total_m).abs() < 0.25 * total_m, "humanoid {profile:?}: {total} vs {total_m} N");
    }
}
