//! The contact wrench on every MuJoCo body during rapier's last step, read from the solver's
//! stored impulses (docs/physics.md §2.5).
//!
//! For each contact point the solver keeps, on the point, the total normal impulse of the step
//! along `d = −normal` on the pair's first collider and the total friction impulse in the
//! constraint's tangent basis, which rapier derives from `d` alone. The impulse on the second
//! collider is the opposite. Impulses over the step's `dt` are forces;
//! the torque is taken about the world origin at the contact point on the first collider.

use rapier3d::geometry::ContactData;
use rapier3d::prelude::*;
use rapier3d::utils::OrthonormalBasis;

use super::super::desc::Vec3;
use super::super::physics::Wrench;
use super::super::pose::{add, cross, rotate};
use super::{f64s, quat64};

/// The friction impulse of a contact point on the first collider, in world axes: the solver's
/// total in its tangent basis `(t1, d × t1)`, `t1 = d.orthonormal_vector()`, which rapier builds
/// from the direction `d` alone (pinned rapier 0.36.1, `compute_tangent_contact_directions`).
fn friction_impulse(d: Vector, data: &ContactData) -> Vec3 {
    let t1 = d.orthonormal_vector();
    let t2 = d.cross(t1);
    let (a, b) = (f64::from(data.tangent_impulse.x), f64::from(data.tangent_impulse.y));
    let (t1, t2) = (f64s(t1), f64s(t2));
    std::array::from_fn(|i| t1[i] * a + t2[i] * b)
}

/// Each of the `nbody` bodies' contact wrench `(τ about the origin, f)` over the last rapier
/// step of `dt` seconds, by MuJoCo body id (`geom_body` maps a collider's geom id to its body; 0
/// is the world, whose row stays zero).
pub(super) fn contact_wrenches(
    narrow_phase: &NarrowPhase,
    colliders: &ColliderSet,
    geom_body: &[usize],
    nbody: usize,
    dt: f64,
) -> Vec<Wrench> {
    let mut out = vec![[0.0; 6]; nbody];
    for pair in narrow_phase.contact_pairs() {
        let c1 = &colliders[pair.collider1];
        let bodies =
            [geom_body[c1.user_data as usize], geom_body[colliders[pair.collider2].user_data as usize]];
        let pose1 = c1.position();
        let (r1, t1) = (quat64(pose1.rotation), f64s(pose1.translation));
        for manifold in pair.solver_manifolds() {
            let direction = -manifold.data.normal;
            let d = f64s(direction);
            for contact in &manifold.data.solver_contacts {
                let point = &manifold.points[contact.contact_indices()[0] as usize];
                let friction = friction_impulse(direction, &point.data);
                let normal = f64::from(point.data.impulse);
                let f: Vec3 = std::array::from_fn(|i| (d[i] * normal + friction[i]) / dt);
                let tau = cross(add(rotate(r1, f64s(point.local_p1)), t1), f);
                for (body, sign) in [(bodies[0], 1.0), (bodies[1], -1.0)] {
                    if body != 0 {
                        for (i, x) in tau.iter().chain(&f).enumerate() {
                            out[body][i] += sign * x;
                        }
                    }
                }
            }
        }
    }
    out
}
