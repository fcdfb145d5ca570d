//! The rapier joints of one MuJoCo body (docs/physics.md §2.2, §2.3): a planar root, or one
//! hinge per rapier link. A body with several hinges (the humanoid's abdomen, hips and
//! shoulders) becomes a chain of links, one per hinge: every link but the last is a massless,
//! colliderless intermediate body, and every link's frame is the body frame at `q = 0`, so each
//! hinge turns about its axis through its anchor in the frame left by the hinges before it —
//! MuJoCo's composition of successive joints.

use rapier3d::prelude::*;

use super::{UnsupportedModel, v3};
use crate::model::desc::{JointKind, ModelDesc, Vec3};

/// The structure [`super::RapierSim::new`] builds: one body under the world (body 1), a free
/// joint only there and alone, and no jointless body welded to the world.
pub(super) fn check_structure(model: &ModelDesc) -> Result<(), UnsupportedModel> {
    for (k, b) in model.bodies.iter().enumerate() {
        if b.parent == 0 && k != 0 {
            return Err(UnsupportedModel(format!("body {} is a second body under the world", b.name)));
        }
        if model.weld_root(k + 1) == 0 {
            return Err(UnsupportedModel(format!("body {} is welded to the world", b.name)));
        }
        let frees = b.joints.iter().filter(|j| j.kind == JointKind::Free).count();
        if frees > 0 && (b.parent != 0 || b.joints.len() != 1) {
            return Err(UnsupportedModel(format!(
                "body {} needs its free joint alone, under the world",
                b.name
            )));
        }
    }
    Ok(())
}

/// One rapier link's joint to the link before it: the joint, the spatial axes of its DOFs in
/// MuJoCo order, and each DOF's rotation axis in the body frame (zero for slides).
pub(super) struct BodyJoint {
    pub data: GenericJoint,
    pub dof_axes: Vec<usize>,
    pub axes_in_body: Vec<Vector>,
}

/// The joints of body `k`, one per rapier link, in MuJoCo's joint order. `in_parent` is the
/// body's pose in its parent's rapier body; the first joint attaches to that body, each later
/// one to the link before it.
pub(super) fn body_joints(
    model: &ModelDesc,
    k: usize,
    in_parent: Pose,
) -> Result<Vec<BodyJoint>, UnsupportedModel> {
    let b = &model.bodies[k];
    let is = |i: usize, kind: JointKind, axis: Vec3| {
        b.joints.get(i).is_some_and(|j| j.kind == kind && j.axis == axis && j.range.is_none())
    };
    let planar = b.parent == 0
        && b.joints.len() == 3
        && is(0, JointKind::Slide, [1.0, 0.0, 0.0])
        && is(1, JointKind::Slide, [0.0, 0.0, 1.0])
        && is(2, JointKind::Hinge, [0.0, 1.0, 0.0]);
    if planar {
        let frame2 = Pose::from_translation(v3(b.joints[2].pos));
        let mask = JointAxesMask::LOCKED_FIXED_AXES
            - (JointAxesMask::LIN_X | JointAxesMask::LIN_Z | JointAxesMask::ANG_Y);
        let data = GenericJointBuilder::new(mask)
            .local_frame1(in_parent * frame2)
            .local_frame2(frame2)
            .contacts_enabled(false)
            .build();
        return Ok(vec![BodyJoint {
            data,
            dof_axes: vec![0, 2, 4],
            axes_in_body: vec![Vector::ZERO, Vector::ZERO, Vector::Y],
        }]);
    }
    if b.parent == 0 || b.joints.is_empty() || b.joints.iter().any(|j| j.kind != JointKind::Hinge) {
        return Err(UnsupportedModel(format!("body {} needs a planar root or hinges only", b.name)));
    }
    let joints = b.joints.iter().enumerate().map(|(i, j)| {
        let axis = v3(j.axis).normalize();
        let frame2 = Pose::from_parts(v3(j.pos), Rotation::from_rotation_arc(Vector::X, axis));
        // The first hinge hangs from the parent's body; a later one from the intermediate link
        // before it, whose frame is the body frame.
        let frame1 = if i == 0 { in_parent * frame2 } else { frame2 };
        let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(frame1)
            .local_frame2(frame2)
            .contacts_enabled(false);
        if let Some([lo, hi]) = j.range {
            builder = builder.limits(JointAxis::AngX, [lo as f32, hi as f32]);
        }
        BodyJoint { data: builder.build(), dof_axes: vec![3], axes_in_body: vec![axis] }
    });
    Ok(joints.collect())
}
