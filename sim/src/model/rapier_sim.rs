//! The generic description → rapier3d builder on multibody (reduced-coordinate) joints, and the
//! [`Physics`] backend stepping it (docs/physics.md §2.2, §2.4).
//!
//! - Planar root: a fixed, colliderless anchor at the origin; anchor → torso is a generic joint
//!   with only `LIN_X`, `LIN_Z`, `ANG_Y` free, which is exactly MuJoCo's rootx/rootz/rooty.
//! - Hinges: `LOCKED_REVOLUTE_AXES` with the MuJoCo axis rotated onto the joint frame's x axis,
//!   so angle sign and zero match MuJoCo. Parent–child contacts are disabled on every joint.
//! - Per DOF: rapier's default 0.1 angular damping zeroed, then MuJoCo's damping, armature and
//!   implicit spring (`stiffness`, `springref`).
//! - Mass: colliders have density 0; each body gets the compiled inertial frame exactly.
//! - Contacts: sliding friction with the `Max` combine rule (MuJoCo takes the max of the two
//!   geoms'), a contact-pair hook implementing MuJoCo's contype/conaffinity OR-rule, and zero
//!   friction on pairs whose larger `condim` is 1 (the hopper's body–body contacts).
//! - Motors: `±axis_world · gear · ctrl` on child and parent every substep.

use std::sync::Arc;

use rapier3d::prelude::*;

use super::desc::{JointKind, ModelDesc, Quat, Shape, Vec3};
use super::inertia::compile_inertials;
use super::params::PhysParams;
use super::physics::{Physics, clamp_to_limits};

/// How an env step is split into rapier steps and solver iterations (docs/physics.md §2.3 Table A).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimConfig {
    /// rapier steps per env step (each of `env dt / substeps` seconds).
    pub substeps: usize,
    /// `IntegrationParameters::num_solver_iterations` (TGS substeps inside one rapier step).
    pub solver_iterations: usize,
}

impl SimConfig {
    /// MuJoCo's timestep: `frame_skip` rapier steps of `timestep`, one solver iteration each.
    pub fn reference(model: &ModelDesc) -> Self {
        Self { substeps: model.frame_skip, solver_iterations: 1 }
    }

    /// One rapier step per env step with 2 solver iterations (TGS substeps of `dt / 2`: 25 ms
    /// cheetah, 8 ms walkers). Cost is dominated by rapier rebuilding the dense multibody mass
    /// matrix once per solver iteration, so this is 2.5× (cheetah) to 4× (walker) cheaper than
    /// [`SimConfig::reference`]; rest poses stay within 5 mm of it and 10k-step random-action
    /// runs stay stable (tests; numbers in the issue 5 report).
    pub fn fast() -> Self {
        Self { substeps: 1, solver_iterations: 2 }
    }
}

fn v3(v: Vec3) -> Vector {
    Vector::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

fn q4(q: Quat) -> Rotation {
    Rotation::from_xyzw(q[1] as f32, q[2] as f32, q[3] as f32, q[0] as f32).normalize()
}

fn pose(p: Vec3, q: Quat) -> Pose {
    Pose::from_parts(v3(p), q4(q))
}

/// MuJoCo's contype/conaffinity/parent filter and its frictionless (`condim` 1) pairs, as
/// precomputed geom-pair tables.
struct ContactFilter {
    ngeom: usize,
    allowed: Vec<bool>,
    frictionless: Vec<bool>,
}

impl ContactFilter {
    fn pair(&self, colliders: &ColliderSet, c1: ColliderHandle, c2: ColliderHandle) -> usize {
        colliders[c1].user_data as usize * self.ngeom + colliders[c2].user_data as usize
    }
}

impl PhysicsHooks for ContactFilter {
    fn filter_contact_pair(&self, ctx: &PairFilterContext) -> Option<SolverFlags> {
        let pair = self.pair(ctx.colliders, ctx.collider1, ctx.collider2);
        self.allowed[pair].then_some(SolverFlags::COMPUTE_RIGID_IMPULSES)
    }

    fn modify_solver_contacts(&self, ctx: &mut ContactModificationContext) {
        if self.frictionless[self.pair(ctx.colliders, ctx.collider1, ctx.collider2)]
            && let Some(manifold) = ctx.rigid_mut()
        {
            *manifold.friction = 0.0;
        }
    }
}

/// Everything rapier mutates while stepping (cloneable, unlike the pipeline's workspace).
#[derive(Clone)]
struct World {
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    ccd: CCDSolver,
    soft_bodies: SoftBodySet,
}

/// One DOF's place in rapier: the link's body, its spatial axis and its generalized index.
#[derive(Debug, Clone, Copy)]
struct DofSlot {
    body: usize,
    axis: usize,
    index: usize,
}

/// A motor's link, parent and joint axis (in the child's frame).
#[derive(Debug, Clone, Copy)]
struct MotorSlot {
    child: usize,
    parent: usize,
    axis: Vector,
    gear: f64,
    ctrlrange: [f64; 2],
}

/// A [`ModelDesc`] built into a rapier3d world, with MuJoCo-layout state.
pub struct RapierSim {
    model: Arc<ModelDesc>,
    initial: World,
    world: World,
    pipeline: PhysicsPipeline,
    integration: IntegrationParameters,
    gravity: Vector,
    substeps: usize,
    hooks: Arc<ContactFilter>,
    handles: Vec<RigidBodyHandle>,
    dofs: Vec<DofSlot>,
    motors: Vec<MotorSlot>,
    qpos0: Vec<f64>,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
}

/// A description this builder cannot express yet (the message names the body).
#[derive(Debug, Clone, thiserror::Error)]
#[error("unsupported model structure: {0}")]
pub struct UnsupportedModel(pub String);

impl RapierSim {
    /// Builds `model` with `params` under `config`, at the model pose (`qpos0`, zero velocity).
    ///
    /// Supported structure: one planar-root body under the world (joints slide x, slide z,
    /// hinge y) and one hinge per other body.
    pub fn new(
        model: Arc<ModelDesc>,
        params: &PhysParams,
        config: SimConfig,
    ) -> Result<Self, UnsupportedModel> {
        let inertials = compile_inertials(&model);
        let mut w = World {
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            ccd: CCDSolver::new(),
            soft_bodies: SoftBodySet::default(),
        };
        let ground = w.bodies.insert(RigidBodyBuilder::fixed());
        let floor_friction = params.geom_friction[0][0] as f32;
        w.colliders.insert_with_parent(
            ColliderBuilder::halfspace(rapier3d::na::Unit::new_unchecked(Vector::Z))
                .friction(floor_friction)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .user_data(0)
                .active_hooks(ActiveHooks::FILTER_CONTACT_PAIRS),
            ground,
            &mut w.bodies,
        );
        let anchor = w.bodies.insert(RigidBodyBuilder::fixed());
        let mut handles = vec![anchor];
        let mut world_poses = vec![Pose::IDENTITY];
        let mut dofs = Vec::with_capacity(model.nv());
        let mut joint_axes = Vec::with_capacity(model.nv());
        let mut geom_id = 1u128;
        for (k, b) in model.bodies.iter().enumerate() {
            let id = k + 1;
            let in_parent = pose(b.pos, b.quat);
            let world_pose = world_poses[b.parent] * in_parent;
            let handle = w.bodies.insert(RigidBodyBuilder::dynamic().pose(world_pose).can_sleep(false));
            let ins = params.inertial(&inertials[id], id);
            w.bodies[handle].set_additional_mass_properties(
                MassProperties::with_principal_inertia_frame(
                    v3(ins.ipos),
                    ins.mass as f32,
                    v3(ins.inertia),
                    q4(ins.iquat),
                ),
                true,
            );
            for g in &b.geoms {
                let shape = match g.shape {
                    Shape::Capsule { radius, half_length } => {
                        ColliderBuilder::capsule_z(half_length as f32, radius as f32)
                    }
                    Shape::Sphere { radius } => ColliderBuilder::ball(radius as f32),
                };
                let friction = params.geom_friction[geom_id as usize][0] as f32;
                // Only condim-1 geoms can form frictionless pairs (the floor has condim 3).
                let hooks = if g.contact.condim == 1 {
                    ActiveHooks::FILTER_CONTACT_PAIRS | ActiveHooks::MODIFY_SOLVER_CONTACTS
                } else {
                    ActiveHooks::FILTER_CONTACT_PAIRS
                };
                w.colliders.insert_with_parent(
                    shape
                        .density(0.0)
                        .position(pose(g.pos, g.quat))
                        .friction(friction)
                        .friction_combine_rule(CoefficientCombineRule::Max)
                        .user_data(geom_id)
                        .active_hooks(hooks),
                    handle,
                    &mut w.bodies,
                );
                geom_id += 1;
            }
            let joint = body_joint(&model, k, in_parent)?;
            let parent = handles[b.parent];
            w.multibody_joints
                .insert(parent, handle, joint.data, true)
                .ok_or_else(|| UnsupportedModel(format!("body {} closes a loop", b.name)))?;
            for (axis, x) in joint.dof_axes.iter().zip(joint.axes_in_body) {
                dofs.push(DofSlot { body: id, axis: *axis, index: 0 });
                joint_axes.push(x);
            }
            handles.push(handle);
            world_poses.push(world_pose);
        }
        for h in &handles[1..] {
            w.bodies[*h].recompute_mass_properties_from_colliders(&w.colliders);
        }
        {
            let (mb, _) = w.multibody_joints.get_mut(MultibodyJointHandle(handles[1].0)).expect("root link");
            mb.forward_kinematics(&w.bodies, true);
            mb.update_rigid_bodies(&mut w.bodies, true);
            mb.damping_mut().fill(0.0);
        }
        let qpos0 = model.qpos0();
        for (d, ((_, j), slot)) in model.joints().zip(dofs.iter_mut()).enumerate() {
            let (mb, link_id) =
                w.multibody_joints.get_mut(MultibodyJointHandle(handles[slot.body].0)).expect("link");
            let first = mb.link(link_id).expect("link").assembly_id();
            let within = dofs_before(&model, d);
            slot.index = first + within;
            mb.damping_mut()[slot.index] = params.dof_damping[d] as f32;
            mb.armature_mut()[slot.index] = j.armature as f32;
            if j.stiffness != 0.0 {
                let link = mb.link_mut(link_id).expect("link");
                link.joint.set_spring(slot.axis, j.stiffness as f32, (j.springref - qpos0[d]) as f32);
            }
        }
        let motors = model
            .motor_dofs()
            .into_iter()
            .zip(&model.motors)
            .map(|(d, m)| MotorSlot {
                child: dofs[d].body,
                parent: model.bodies[dofs[d].body - 1].parent,
                axis: joint_axes[d],
                gear: m.gear,
                ctrlrange: m.ctrlrange,
            })
            .collect();
        let ngeom = model.ngeom();
        let allowed = (0..ngeom * ngeom).map(|i| model.geoms_collide(i / ngeom, i % ngeom)).collect();
        let frictionless =
            (0..ngeom * ngeom).map(|i| model.pair_is_frictionless(i / ngeom, i % ngeom)).collect();
        let mut integration = IntegrationParameters {
            dt: (model.dt() / config.substeps as f64) as f32,
            ..IntegrationParameters::default()
        };
        integration.num_solver_iterations = config.solver_iterations;
        let mut sim = Self {
            gravity: v3(model.gravity),
            initial: w.clone(),
            world: w,
            pipeline: PhysicsPipeline::new(),
            integration,
            substeps: config.substeps,
            hooks: Arc::new(ContactFilter { ngeom, allowed, frictionless }),
            handles,
            dofs,
            motors,
            qpos: qpos0.clone(),
            qvel: vec![0.0; model.nv()],
            qpos0,
            model,
        };
        sim.read_state();
        Ok(sim)
    }

    fn read_state(&mut self) {
        let w = &self.world;
        for (d, slot) in self.dofs.iter().enumerate() {
            let (mb, link_id) =
                w.multibody_joints.get(MultibodyJointHandle(self.handles[slot.body].0)).expect("link");
            let coords = mb.link(link_id).expect("link").joint().coords();
            self.qpos[d] = f64::from(coords[slot.axis]) + self.qpos0[d];
            self.qvel[d] = f64::from(mb.generalized_velocity()[slot.index]);
        }
    }

    fn apply_motors(&mut self, ctrl: &[f64]) {
        for h in &self.handles[1..] {
            self.world.bodies[*h].reset_torques(false);
        }
        for (m, &c) in self.motors.iter().zip(ctrl) {
            let tau = (m.gear * c.clamp(m.ctrlrange[0], m.ctrlrange[1])) as f32;
            let child = &mut self.world.bodies[self.handles[m.child]];
            let t = *child.rotation() * m.axis * tau;
            child.add_torque(t, false);
            self.world.bodies[self.handles[m.parent]].add_torque(-t, false);
        }
    }
}

/// The rapier joint of body `k`, the spatial axes of its DOFs in MuJoCo order, and each DOF's
/// rotation axis in the body frame (zero for slides).
struct BodyJoint {
    data: GenericJoint,
    dof_axes: Vec<usize>,
    axes_in_body: Vec<Vector>,
}

fn body_joint(model: &ModelDesc, k: usize, in_parent: Pose) -> Result<BodyJoint, UnsupportedModel> {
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
        return Ok(BodyJoint {
            data,
            dof_axes: vec![0, 2, 4],
            axes_in_body: vec![Vector::ZERO, Vector::ZERO, Vector::Y],
        });
    }
    match b.joints.as_slice() {
        [j] if j.kind == JointKind::Hinge && b.parent != 0 => {
            let axis = v3(j.axis).normalize();
            let frame2 = Pose::from_parts(v3(j.pos), Rotation::from_rotation_arc(Vector::X, axis));
            let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(in_parent * frame2)
                .local_frame2(frame2)
                .contacts_enabled(false);
            if let Some([lo, hi]) = j.range {
                builder = builder.limits(JointAxis::AngX, [lo as f32, hi as f32]);
            }
            Ok(BodyJoint { data: builder.build(), dof_axes: vec![3], axes_in_body: vec![axis] })
        }
        _ => Err(UnsupportedModel(format!("body {} needs a planar root or a single hinge", b.name))),
    }
}

/// How many DOFs of the same body precede DOF `d`.
fn dofs_before(model: &ModelDesc, d: usize) -> usize {
    let bodies: Vec<usize> = model.joints().map(|(b, _)| b).collect();
    bodies[..d].iter().filter(|&&b| b == bodies[d]).count()
}

impl Clone for RapierSim {
    fn clone(&self) -> Self {
        Self {
            model: self.model.clone(),
            initial: self.initial.clone(),
            world: self.world.clone(),
            pipeline: PhysicsPipeline::new(),
            integration: self.integration,
            gravity: self.gravity,
            substeps: self.substeps,
            hooks: self.hooks.clone(),
            handles: self.handles.clone(),
            dofs: self.dofs.clone(),
            motors: self.motors.clone(),
            qpos0: self.qpos0.clone(),
            qpos: self.qpos.clone(),
            qvel: self.qvel.clone(),
        }
    }
}

impl Physics for RapierSim {
    fn model(&self) -> &ModelDesc {
        &self.model
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) {
        self.world = self.initial.clone();
        let qpos = clamp_to_limits(&self.model, qpos);
        let mut disp = vec![0.0f32; self.dofs.len()];
        for (d, slot) in self.dofs.iter().enumerate() {
            disp[slot.index] = (qpos[d] - self.qpos0[d]) as f32;
        }
        let w = &mut self.world;
        let (mb, _) = w.multibody_joints.get_mut(MultibodyJointHandle(self.handles[1].0)).expect("root link");
        mb.apply_displacements(&disp);
        for (slot, &v) in self.dofs.iter().zip(qvel) {
            mb.generalized_velocity_mut()[slot.index] = v as f32;
        }
        mb.forward_kinematics(&w.bodies, false);
        mb.update_rigid_bodies(&mut w.bodies, true);
        self.read_state();
    }

    fn step(&mut self, ctrl: &[f64]) {
        let hooks = self.hooks.clone();
        for _ in 0..self.substeps {
            self.apply_motors(ctrl);
            let w = &mut self.world;
            self.pipeline.step(
                self.gravity,
                &self.integration,
                &mut w.islands,
                &mut w.broad_phase,
                &mut w.narrow_phase,
                &mut w.bodies,
                &mut w.colliders,
                &mut w.impulse_joints,
                &mut w.multibody_joints,
                &mut w.soft_bodies,
                &mut w.ccd,
                hooks.as_ref(),
                &(),
            );
        }
        self.read_state();
    }

    fn qpos(&self) -> &[f64] {
        &self.qpos
    }

    fn qvel(&self) -> &[f64] {
        &self.qvel
    }

    fn xpos(&self, body: usize) -> Vec3 {
        if body == 0 {
            return [0.0; 3];
        }
        let t = self.world.bodies[self.handles[body]].translation();
        [f64::from(t.x), f64::from(t.y), f64::from(t.z)]
    }

    fn clone_box(&self) -> Box<dyn Physics> {
        Box::new(self.clone())
    }
}
