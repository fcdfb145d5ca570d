//! MuJoCo's body quantities recomputed from `qpos`/`qvel` in `f64`: body frames and inertial
//! frames (`mj_kinematics`), the subtree centre of mass and the com-based inertias and velocities
//! (`mj_comPos`, `mj_comVel`). The humanoid's observation (`cinert`, `cvel`) and reward (the
//! whole body's centre of mass) read them (docs/families.md §1.4, docs/physics.md §2.3).
//!
//! Everything is plain `f64` arithmetic on the description and the state, with `sin`/`cos` from
//! `omrl_kernels::math`, so the results are the same bits on every CPU and do not depend on the
//! engine: rapier and MuJoCo states go through the same code.
//!
//! MuJoCo's conventions:
//! - `cinert[b]` (10 numbers): the body's inertia about its centre of mass, rotated into world
//!   axes, shifted by the parallel-axis term to the point `c` = the subtree centre of mass of the
//!   body's root (the body under the world), in the order `(xx, yy, zz, xy, xz, yz)`; then
//!   `m·(xipos − c)` and `m`.
//! - `cvel[b]` (6 numbers): the body's spatial velocity `(ω, v)` in world axes, with `v` the
//!   velocity of the point of the body that coincides with `c`.
//! - The world body's rows are zeros.

use super::desc::{JointKind, ModelDesc, Quat, Vec3, axis_angle};
use super::inertia::Inertial;
use super::physics::Wrench;
use super::pose::{add, cross, quat_mul, rotate};

/// How one DOF moves its body, in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
enum DofMotion {
    /// A rotation about `axis` (unit) through `anchor`.
    Rotation { axis: Vec3, anchor: Vec3 },
    /// A translation along `axis` (unit).
    Translation { axis: Vec3 },
}

/// Body frames of one state (MuJoCo `xpos`, `xquat`, `xipos`, and the inertial frames'
/// orientations), indexed by body id (0 = world), and each DOF's motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    /// Body frame origins.
    pub xpos: Vec<Vec3>,
    /// Body frame orientations (unit quaternions).
    pub xquat: Vec<Quat>,
    /// Centres of mass.
    pub xipos: Vec<Vec3>,
    /// Principal inertia axes (`xquat · iquat`).
    pub xiquat: Vec<Quat>,
    dofs: Vec<(usize, DofMotion)>,
}

fn normalize(q: Quat) -> Quat {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}

fn unit(v: Vec3) -> Vec3 {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(v: Vec3, s: f64) -> Vec3 {
    [v[0] * s, v[1] * s, v[2] * s]
}

/// Body frames and DOF motions of `qpos` (MuJoCo's `mj_kinematics`): a free joint places its body
/// at `qpos[0..3]` with the normalised `qpos[3..7]`; otherwise a body sits at its pose in its
/// parent, and each joint in turn rotates it about the joint's axis through its anchor (hinge) or
/// moves it along the axis (slide), by `qpos − qpos0`.
pub fn forward(model: &ModelDesc, inertials: &[Inertial], qpos: &[f64]) -> Kinematics {
    let nbody = model.nbody();
    let mut k = Kinematics {
        xpos: vec![[0.0; 3]; nbody],
        xquat: vec![[1.0, 0.0, 0.0, 0.0]; nbody],
        xipos: vec![[0.0; 3]; nbody],
        xiquat: vec![[1.0, 0.0, 0.0, 0.0]; nbody],
        dofs: Vec::with_capacity(model.nv()),
    };
    let qpos0 = model.qpos0();
    let mut addresses = model.joint_addresses().peekable();
    for (i, b) in model.bodies.iter().enumerate() {
        let id = i + 1;
        let (mut pos, mut quat) = (
            add(k.xpos[b.parent], rotate(k.xquat[b.parent], b.pos)),
            quat_mul(k.xquat[b.parent], normalize(b.quat)),
        );
        while let Some(a) = addresses.next_if(|a| a.body == id) {
            let j = a.joint;
            match j.kind {
                JointKind::Free => {
                    let q = &qpos[a.qpos..a.qpos + 7];
                    pos = [q[0], q[1], q[2]];
                    quat = normalize([q[3], q[4], q[5], q[6]]);
                    for e in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                        k.dofs.push((id, DofMotion::Translation { axis: e }));
                    }
                    for e in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                        k.dofs.push((id, DofMotion::Rotation { axis: rotate(quat, e), anchor: pos }));
                    }
                }
                JointKind::Hinge => {
                    let anchor = add(pos, rotate(quat, j.pos));
                    let axis = rotate(quat, unit(j.axis));
                    k.dofs.push((id, DofMotion::Rotation { axis, anchor }));
                    quat = quat_mul(quat, axis_angle(j.axis, qpos[a.qpos] - qpos0[a.qpos]));
                    pos = sub(anchor, rotate(quat, j.pos));
                }
                JointKind::Slide => {
                    let axis = rotate(quat, unit(j.axis));
                    k.dofs.push((id, DofMotion::Translation { axis }));
                    pos = add(pos, scale(axis, qpos[a.qpos] - qpos0[a.qpos]));
                }
            }
        }
        let quat = normalize(quat);
        k.xpos[id] = pos;
        k.xquat[id] = quat;
        k.xipos[id] = add(pos, rotate(quat, inertials[id].ipos));
        k.xiquat[id] = quat_mul(quat, inertials[id].iquat);
    }
    k
}

/// The body under the world that `b` hangs from (MuJoCo's `body_rootid`; 0 for the world).
pub fn root_of(model: &ModelDesc, mut b: usize) -> usize {
    while b != 0 && model.bodies[b - 1].parent != 0 {
        b = model.bodies[b - 1].parent;
    }
    b
}

/// MuJoCo's `subtree_com`: the centre of mass of each body's subtree (the world's: of everything;
/// a massless subtree's is its body's `xipos`, as MuJoCo's division by a zero mass is guarded).
pub fn subtree_com(model: &ModelDesc, inertials: &[Inertial], k: &Kinematics) -> Vec<Vec3> {
    let nbody = model.nbody();
    let mut moment: Vec<Vec3> = (0..nbody).map(|b| scale(k.xipos[b], inertials[b].mass)).collect();
    let mut mass: Vec<f64> = inertials.iter().map(|i| i.mass).collect();
    for b in (1..nbody).rev() {
        let p = model.bodies[b - 1].parent;
        moment[p] = add(moment[p], moment[b]);
        mass[p] += mass[b];
    }
    (0..nbody).map(|b| if mass[b] < 1e-15 { k.xipos[b] } else { scale(moment[b], 1.0 / mass[b]) }).collect()
}

/// The rotation matrix of a unit quaternion (row-major).
fn matrix(q: Quat) -> [[f64; 3]; 3] {
    let cols = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].map(|e| rotate(q, e));
    std::array::from_fn(|r| std::array::from_fn(|c| cols[c][r]))
}

/// MuJoCo's `cinert` (nbody × 10), row 0 (the world) zeros.
pub fn cinert(model: &ModelDesc, inertials: &[Inertial], k: &Kinematics, com: &[Vec3]) -> Vec<[f64; 10]> {
    let mut out = vec![[0.0; 10]; model.nbody()];
    for (b, row) in out.iter_mut().enumerate().skip(1) {
        let (m, d) = (inertials[b].mass, sub(k.xipos[b], com[root_of(model, b)]));
        let r = matrix(k.xiquat[b]);
        let i = inertials[b].inertia;
        let t = |a: usize, c: usize| {
            r[a][0] * i[0] * r[c][0] + r[a][1] * i[1] * r[c][1] + r[a][2] * i[2] * r[c][2]
        };
        *row = [
            t(0, 0) + m * (d[1] * d[1] + d[2] * d[2]),
            t(1, 1) + m * (d[0] * d[0] + d[2] * d[2]),
            t(2, 2) + m * (d[0] * d[0] + d[1] * d[1]),
            t(0, 1) - m * d[0] * d[1],
            t(0, 2) - m * d[0] * d[2],
            t(1, 2) - m * d[1] * d[2],
            m * d[0],
            m * d[1],
            m * d[2],
            m,
        ];
    }
    out
}

/// MuJoCo's `cvel` (nbody × 6), row 0 (the world) zeros: each body's `(ω, v)` accumulated from its
/// parent's through its DOFs, with every DOF's motion taken at the root's subtree centre of mass.
pub fn cvel(model: &ModelDesc, k: &Kinematics, qvel: &[f64], com: &[Vec3]) -> Vec<[f64; 6]> {
    let mut out = vec![[0.0; 6]; model.nbody()];
    let mut dofs = k.dofs.iter().zip(qvel).peekable();
    for (i, b) in model.bodies.iter().enumerate() {
        let id = i + 1;
        let c = com[root_of(model, id)];
        let mut v = out[b.parent];
        while let Some((&(_, motion), &qd)) = dofs.next_if(|((body, _), _)| *body == id) {
            let (w, l) = match motion {
                DofMotion::Rotation { axis, anchor } => (axis, cross(axis, sub(c, anchor))),
                DofMotion::Translation { axis } => ([0.0; 3], axis),
            };
            for a in 0..3 {
                v[a] += w[a] * qd;
                v[3 + a] += l[a] * qd;
            }
        }
        out[id] = v;
    }
    out
}

/// MuJoCo's `cfrc_ext` (nbody × 6) from wrenches about the world origin
/// ([`super::Physics::contact_wrenches`]): each body's torque moved to the subtree centre of mass
/// of its root, `τ_c = τ_o − c × f`, the force unchanged; row 0 (the world) zeros.
pub fn com_based(model: &ModelDesc, com: &[Vec3], wrenches: &[Wrench]) -> Vec<Wrench> {
    (0..model.nbody())
        .map(|b| {
            if b == 0 {
                return [0.0; 6];
            }
            let w = wrenches[b];
            let f = [w[3], w[4], w[5]];
            let cf = cross(com[root_of(model, b)], f);
            [w[0] - cf[0], w[1] - cf[1], w[2] - cf[2], f[0], f[1], f[2]]
        })
        .collect()
}

/// The mass-weighted mean of every body's centre of mass (the reference humanoid's
/// `mass_center`).
pub fn mass_center(inertials: &[Inertial], k: &Kinematics) -> Vec3 {
    let total: f64 = inertials.iter().map(|i| i.mass).sum();
    let moment = inertials.iter().zip(&k.xipos).fold([0.0; 3], |acc, (i, p)| add(acc, scale(*p, i.mass)));
    scale(moment, 1.0 / total)
}

#[cfg(test)]
mod tests;
