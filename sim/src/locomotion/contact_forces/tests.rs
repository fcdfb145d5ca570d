//! The computed contact forces are physical (they carry the weight at rest and account for every
//! change of momentum) and change nothing but the contact terms.

use rand::Rng;

use super::*;
use crate::locomotion::{LocoEnv, Profile};
use crate::model::ModelDesc;
use crate::model::desc::Vec3;
use crate::model::inertia::compile_inertials;
use crate::model::kinematics::{cvel, root_of};
use crate::seeding::stream;
use crate::{Env, TaskFamily};

/// The robot's linear momentum `Σ m_b · v(xipos_b)` at `(qpos, qvel)`.
fn momentum(model: &ModelDesc, inertials: &[Inertial], qpos: &[f64], qvel: &[f64]) -> Vec3 {
    let k = forward(model, inertials, qpos);
    let com = subtree_com(model, inertials, &k);
    let v = cvel(model, &k, qvel, &com);
    let mut p = [0.0; 3];
    for b in 1..model.nbody() {
        let c = com[root_of(model, b)];
        let r: Vec3 = std::array::from_fn(|i| k.xipos[b][i] - c[i]);
        let w = [v[b][0], v[b][1], v[b][2]];
        let wr = [w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0]];
        for i in 0..3 {
            p[i] += inertials[b].mass * (v[b][3 + i] + wr[i]);
        }
    }
    p
}

fn total_force(wrenches: &[Wrench]) -> Vec3 {
    wrenches.iter().fold([0.0; 3], |f, w| [f[0] + w[3], f[1] + w[4], f[2] + w[5]])
}

fn norm(v: Vec3) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[test]
fn contact_impulses_account_for_every_change_of_momentum() {
    // One rapier step per env step (the fast profile), so the step's contact forces over dt are
    // its whole external impulse besides gravity. Without actions, so that the momentum read at
    // the step's end pose is the integrator's to first order: the ant drops onto its feet and
    // settles over 100 steps; the humanoid's first 20 steps are its knees giving way, before its
    // fall spins it fast enough for that reading to lag (5% by step 100).
    let envs: [(&str, LocoEnv, usize, f64); 2] = [
        ("ant", AntGoal::with_contact_forces(Profile::Fast, ContactForces::Computed).env(0), 100, 0.01),
        (
            "humanoid",
            HumanoidDir::with_contact_forces(Profile::Fast, ContactForces::Computed).env(0),
            20,
            0.02,
        ),
    ];
    for (name, mut env, steps, tolerance) in envs {
        let model = env.physics().model().clone();
        let inertials = compile_inertials(&model);
        let mass: f64 = inertials.iter().map(|i| i.mass).sum();
        let dt = model.dt();
        let mut rng = stream(3, &["contact-momentum", name]);
        env.reset(&mut rng);
        let (mut residual, mut impulse) = (0.0, 0.0);
        for _ in 0..steps {
            let before = momentum(&model, &inertials, env.physics().qpos(), env.physics().qvel());
            env.step(&vec![0.0; env.action_dim()]);
            let p = env.physics();
            let after = momentum(&model, &inertials, p.qpos(), p.qvel());
            let f = total_force(&p.contact_wrenches());
            let contact: Vec3 = std::array::from_fn(|i| f[i] * dt);
            let expected: Vec3 = std::array::from_fn(|i| contact[i] + mass * model.gravity[i] * dt);
            residual += norm(std::array::from_fn(|i| after[i] - before[i] - expected[i]));
            impulse += norm(contact);
        }
        println!("{name}: momentum residual {residual:.4} against a contact impulse of {impulse:.4} N·s");
        let weight_impulse = -mass * model.gravity[2] * dt * steps as f64;
        assert!(impulse > 0.5 * weight_impulse, "{name}: hardly any contact ({impulse} N·s)");
        assert!(residual < tolerance * impulse, "{name}: residual {residual} vs impulse {impulse}");
    }
}

#[test]
fn at_rest_the_feet_carry_the_weight() {
    for profile in [Profile::Reference, Profile::Fast] {
        let family = AntGoal::with_contact_forces(profile, ContactForces::Computed);
        let mut env = family.env(0);
        let model = env.physics().model().clone();
        let mass: f64 = compile_inertials(&model).iter().map(|i| i.mass).sum();
        env.set_state(&model.qpos0(), &vec![0.0; model.nv()]);
        assert!(env.physics().contact_wrenches().iter().flatten().all(|&x| x == 0.0), "zeros before a step");
        for _ in 0..20 {
            env.step(&[0.0; 8]);
        }
        // Settled, the ant still rocks by a few mm/s, and one physics step's force with it: the
        // mean over the next 2 s carries the weight.
        let mut mean = [0.0; 3];
        for _ in 0..40 {
            env.step(&[0.0; 8]);
            let f = total_force(&env.physics().contact_wrenches());
            (0..3).for_each(|i| mean[i] += f[i] / 40.0);
        }
        let w = env.physics().contact_wrenches();
        let weight = -mass * model.gravity[2];
        println!("{profile:?}: mean contact force {mean:?} against a weight of {weight:.4} N");
        assert!((mean[2] - weight).abs() < 0.02 * weight, "{profile:?}: {mean:?} vs {weight}");
        assert!(norm([mean[0], mean[1], 0.0]) < 0.05 * weight, "{profile:?}: {mean:?}");
        // Only the four lower legs touch the floor, and each carries a share.
        let touching: Vec<&str> =
            (1..model.nbody()).filter(|&b| w[b][5] != 0.0).map(|b| model.bodies[b - 1].name).collect();
        assert_eq!(touching.len(), 4, "{touching:?}");
        assert!((1..model.nbody()).all(|b| w[b][5] >= 0.0 && w[b][5] < 0.5 * weight), "{w:?}");
        let cost = family.rules(0).contact_cost(env.physics());
        assert!(cost > 0.0 && cost < 0.5e-3 * 14.0 * 6.0, "{cost}");
        assert_eq!(AntGoal::new(profile).rules(0).contact_cost(env.physics()), 0.0);
    }
}

#[test]
fn only_the_contact_terms_differ_from_the_reference_families() {
    // (the reference family, its `-contacts` variant, the observation entries they share)
    type Pair = (Box<dyn TaskFamily>, Box<dyn TaskFamily>, usize);
    let pairs: [Pair; 2] = [
        (
            Box::new(AntGoal::default()),
            Box::new(AntGoal::with_contact_forces(Profile::Reference, ContactForces::Computed)),
            29,
        ),
        (
            Box::new(HumanoidDir::default()),
            Box::new(HumanoidDir::with_contact_forces(Profile::Reference, ContactForces::Computed)),
            292,
        ),
    ];
    for (zero, computed, shared) in &pairs {
        assert_eq!(computed.name(), format!("{}-contacts", zero.name()));
        assert_eq!((computed.obs_dim(), computed.action_dim()), (zero.obs_dim(), zero.action_dim()));
        let (mut a, mut b) = (zero.make_env(3), computed.make_env(3));
        let (mut ra, mut rb) = (stream(5, &["contacts"]), stream(5, &["contacts"]));
        assert_eq!(a.reset(&mut ra), b.reset(&mut rb));
        let (mut costs, mut contact_obs) = (0.0, 0.0);
        for _ in 0..50 {
            let act: Vec<f64> = (0..a.action_dim()).map(|_| ra.random_range(-1.0..=1.0)).collect();
            let (sa, sb) = (a.step(&act), b.step(&act));
            assert_eq!(sa.obs[..*shared], sb.obs[..*shared], "{}", computed.name());
            assert!(sa.obs[*shared..].iter().all(|&x| x == 0.0));
            assert_eq!((sa.terminated, sa.truncated), (sb.terminated, sb.truncated));
            assert!(sb.reward <= sa.reward, "a cost, never a bonus");
            costs += sa.reward - sb.reward;
            contact_obs += sb.obs[*shared..].iter().map(|x| x.abs()).sum::<f64>();
        }
        println!("{}: contact costs {costs:.4} over 50 steps", computed.name());
        assert!(costs > 0.0, "{}", computed.name());
        assert_eq!(contact_obs > 0.0, *shared < computed.obs_dim(), "{}", computed.name());
    }
}
