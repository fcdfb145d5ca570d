//! Body frames, `cinert` and `cvel` on hand cases and against finite differences of the frames.
#![allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance

use super::*;
use crate::model::inertia::compile_inertials;
use crate::model::pose::conj;
use crate::model::robots;

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

/// A humanoid state away from the model pose: torso moved, tilted and yawed, every joint inside
/// its range.
fn humanoid_state() -> (Vec<f64>, Vec<f64>) {
    let m = robots::humanoid();
    let q = normalize([0.95, 0.1, -0.2, 0.15]);
    let mut qpos = vec![0.3, -0.2, 1.25];
    qpos.extend(q);
    for (a, j) in m.joint_addresses().skip(1).map(|a| (a, a.joint)) {
        let [lo, hi] = j.range.unwrap();
        qpos.push(lo + (hi - lo) * (0.3 + 0.4 * ((a.dof as f64) * 0.37).fract()));
    }
    let qvel = (0..m.nv()).map(|i| 0.5 * omrl_kernels::math::sin(1.7 * i as f64 + 0.3)).collect();
    (qpos, qvel)
}

#[test]
fn model_pose_composes_body_offsets() {
    let m = robots::humanoid();
    let ins = compile_inertials(&m);
    let k = forward(&m, &ins, &m.qpos0());
    // The shin hangs from the pelvis through two slightly tilted bodies: lwaist and pelvis are each
    // turned by 2·asin(0.002/…) ≈ −0.004 rad about y.
    let t = k.xpos[m.body_id("torso").unwrap()];
    assert_eq!(t, [0.0, 0.0, 1.4]);
    let lw = k.xpos[m.body_id("lwaist").unwrap()];
    assert!(close(&lw, &[-0.01, 0.0, 1.14], 1e-15), "{lw:?}");
    let pelvis = k.xpos[m.body_id("pelvis").unwrap()];
    let a = 2.0 * (0.002f64).atan();
    // lwaist's frame is pitched by −a about y, so its −z axis points to (sin a, 0, −cos a).
    let expect = [-0.01 + 0.165 * a.sin(), 0.0, 1.14 - 0.165 * a.cos()];
    assert!(close(&pelvis, &expect, 1e-12), "{pelvis:?} vs {expect:?}");
    // The arms hang from the torso untilted.
    let rl = k.xpos[m.body_id("right_lower_arm").unwrap()];
    assert!(close(&rl, &[0.18, -0.35, 1.28], 1e-12), "{rl:?}");
}

#[test]
fn hinges_rotate_about_their_anchor_in_the_frame_left_by_earlier_hinges() {
    // abdomen_z by 90° then abdomen_y: the y hinge turns about the lwaist's rotated y axis (the
    // world's −x), through the anchor at z + 0.065.
    let m = robots::humanoid();
    let ins = compile_inertials(&m);
    let mut qpos = m.qpos0();
    let (z, y) = (m.qpos_of("abdomen_z").unwrap(), m.qpos_of("abdomen_y").unwrap());
    qpos[z] = std::f64::consts::FRAC_PI_2;
    qpos[y] = 0.3;
    let k = forward(&m, &ins, &qpos);
    let lw = m.body_id("lwaist").unwrap();
    let axis_y = rotate(k.xquat[lw], [0.0, 1.0, 0.0]);
    // lwaist's frame is the pitch-tilted frame turned by 90° about z and then about its own y.
    let tilt = normalize(m.bodies[lw - 1].quat);
    let expect =
        rotate(quat_mul(tilt, axis_angle([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2)), [0.0, 1.0, 0.0]);
    assert!(close(&axis_y, &expect, 1e-12));
    // The anchor does not move: xpos + R·(0, 0, 0.065) equals its value at the model pose.
    let k0 = forward(&m, &ins, &m.qpos0());
    let anchor = |k: &Kinematics| add(k.xpos[lw], rotate(k.xquat[lw], [0.0, 0.0, 0.065]));
    assert!(close(&anchor(&k), &anchor(&k0), 1e-12));
    assert!(!close(&k.xpos[lw], &k0.xpos[lw], 1e-3));
}

#[test]
fn cinert_of_the_model_pose_is_each_bodys_inertia_shifted_to_the_com() {
    let m = robots::humanoid();
    let ins = compile_inertials(&m);
    let k = forward(&m, &ins, &m.qpos0());
    let com = subtree_com(&m, &ins, &k);
    let total: f64 = ins.iter().map(|i| i.mass).sum();
    assert!((com[1][0] - mass_center(&ins, &k)[0]).abs() < 1e-15);
    let rows = cinert(&m, &ins, &k, &com);
    assert_eq!(rows[0], [0.0; 10]);
    // Σ m·(xipos − c) = 0 and Σ m = total.
    let s: [f64; 4] = std::array::from_fn(|a| rows.iter().map(|r| r[6 + a]).sum());
    assert!(s[..3].iter().all(|x| x.abs() < 1e-12) && (s[3] - total).abs() < 1e-12, "{s:?}");
    // A foot is a sphere: isotropic 2/5·m·r² plus the parallel-axis term.
    let f = m.body_id("right_foot").unwrap();
    let (mass, d) = (ins[f].mass, sub(k.xipos[f], com[1]));
    let i0 = 0.4 * mass * 0.075 * 0.075;
    assert!((rows[f][0] - (i0 + mass * (d[1] * d[1] + d[2] * d[2]))).abs() < 1e-12);
    assert!((rows[f][3] + mass * d[0] * d[1]).abs() < 1e-12 && rows[f][9] == mass);
}

#[test]
fn cvel_is_each_bodys_velocity_at_the_subtree_com() {
    // Finite differences: advance the state by ε along qvel and compare each body's frame motion.
    let m = robots::humanoid();
    let ins = compile_inertials(&m);
    let (qpos, qvel) = humanoid_state();
    let k = forward(&m, &ins, &qpos);
    let com = subtree_com(&m, &ins, &k);
    let v = cvel(&m, &k, &qvel, &com);
    let eps = 1e-6;
    let mut ahead = qpos.clone();
    for i in 0..3 {
        ahead[i] += eps * qvel[i];
    }
    // The free joint's angular velocity is in the body frame: q ← q ⊗ (1, ε·ω/2).
    let q = [qpos[3], qpos[4], qpos[5], qpos[6]];
    let dq = quat_mul(q, [1.0, eps * qvel[3] / 2.0, eps * qvel[4] / 2.0, eps * qvel[5] / 2.0]);
    ahead[3..7].copy_from_slice(&normalize(dq));
    for i in 7..m.nq() {
        ahead[i] += eps * qvel[i - 1];
    }
    let k2 = forward(&m, &ins, &ahead);
    for (b, vb) in v.iter().enumerate().skip(1) {
        // ω from the change of orientation, v(c) from the motion of the body origin.
        let d = quat_mul(conj(k.xquat[b]), k2.xquat[b]);
        let omega = rotate(k.xquat[b], [2.0 * d[1] / eps, 2.0 * d[2] / eps, 2.0 * d[3] / eps]);
        let v_origin = scale(sub(k2.xpos[b], k.xpos[b]), 1.0 / eps);
        let v_c = add(v_origin, cross(omega, sub(com[1], k.xpos[b])));
        assert!(close(&vb[..3], &omega, 1e-5), "body {b} ω {:?} vs {omega:?}", &vb[..3]);
        assert!(close(&vb[3..], &v_c, 1e-5), "body {b} v {:?} vs {v_c:?}", &vb[3..]);
    }
    assert_eq!(v[0], [0.0; 6]);
}
