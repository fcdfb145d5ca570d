//! The generic description → rapier3d builder on multibody (reduced-coordinate) joints, and the
//! [`Physics`] backend stepping it (docs/physics.md §2.2, §2.4).
//!
//! - Planar root: a fixed, colliderless anchor at the origin; anchor → torso is a generic joint
//!   with only `LIN_X`, `LIN_Z`, `ANG_Y` free, which is exactly MuJoCo's rootx/rootz/rooty.
//! - Free root (the ant): the torso is the multibody's root link, which rapier gives 6 free DOFs
//!   (linear velocity of the link's frame origin and angular velocity, both in the world frame).
//!   The link's frame is put at the weld's centre of mass, and state is converted to MuJoCo's
//!   free-joint layout on the way in and out (docs/physics.md §2.2).
//! - Jointless bodies are welded: their colliders and mass join the rapier body of the body they
//!   hang from (MuJoCo's weld, [`ModelDesc::weld_root`]); masses combine in f64.
//! - Hinges: `LOCKED_REVOLUTE_AXES` with the MuJoCo axis rotated onto the joint frame's x axis,
//!   so angle sign and zero match MuJoCo. Parent–child contacts are disabled on every joint.
//!   Several hinges in one body (the humanoid) chain through massless intermediate links.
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
use super::inertia::{compile_inertials, weld_inertials};
use super::params::PhysParams;
use super::physics::{Physics, Wrench, clamp_to_limits};
use super::pose::{Pose64, add, conj, cross, quat_mul, rotate};

mod contacts;
mod joints;
use joints::{body_joints, check_structure};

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

    /// One rapier step per env step with one solver iteration (a TGS substep of the whole `dt`:
    /// 50 ms cheetah and ant, 15 ms humanoid, 8 ms walkers). Cost is dominated by rapier
    /// rebuilding the dense multibody mass matrix once per solver iteration, so this is 3.3×
    /// (walker) to 6.6× (cheetah) cheaper than [`SimConfig::reference`]; the MuJoCo cross-checks
    /// pass on it at the reference profile's tolerances (docs/physics.md §2.3).
    pub fn fast() -> Self {
        Self { substeps: 1, solver_iterations: 1 }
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

/// A one-DOF joint's place in rapier: the MuJoCo body and the joint's place among its joints,
/// the rapier link it moves and the link before it, its spatial axis and place within the link's
/// joint, its generalized index, and its `qpos`/`qvel` addresses.
#[derive(Debug, Clone, Copy)]
struct DofSlot {
    body: usize,
    joint: usize,
    link: RigidBodyHandle,
    parent_link: RigidBodyHandle,
    axis: usize,
    within_link: usize,
    index: usize,
    qpos: usize,
    dof: usize,
}

/// A free joint: the MuJoCo body (the multibody's root link), its first generalized index and its
/// `qpos`/`qvel` addresses.
#[derive(Debug, Clone, Copy)]
struct FreeSlot {
    body: usize,
    index: usize,
    qpos: usize,
    dof: usize,
}

/// A motor's rapier link, the link before it and the joint axis (in the child's frame).
#[derive(Debug, Clone, Copy)]
struct MotorSlot {
    child: RigidBodyHandle,
    parent: RigidBodyHandle,
    axis: Vector,
    gear: f64,
    ctrlrange: [f64; 2],
}

/// A [`ModelDesc`] built into a rapier3d world, with MuJoCo-layout state.
///
/// One rapier body per *weld*: a body with joints and the jointless bodies welded to it
/// ([`ModelDesc::weld_root`]) share one rigid body carrying all their colliders and their combined
/// mass. `handles` and `frames` are indexed by MuJoCo body id (0 = the fixed anchor): the rapier
/// body, and the MuJoCo body frame within it when that differs from the rapier body's own frame
/// (welded bodies; a free root, whose rapier frame sits at its weld's centre of mass).
pub struct RapierSim {
    model: Arc<ModelDesc>,
    initial: World,
    world: World,
    pipeline: PhysicsPipeline,
    integration: IntegrationParameters,
    gravity: Vector,
    substeps: usize,
    hooks: Arc<ContactFilter>,
    geom_body: Vec<usize>,
    handles: Vec<RigidBodyHandle>,
    frames: Vec<Option<Pose>>,
    links: Vec<RigidBodyHandle>,
    dofs: Vec<DofSlot>,
    free: Vec<FreeSlot>,
    motors: Vec<MotorSlot>,
    qpos0: Vec<f64>,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    ctrl: Vec<f64>,
}

/// A description this builder cannot express yet (the message names the body).
#[derive(Debug, Clone, thiserror::Error)]
#[error("unsupported model structure: {0}")]
pub struct UnsupportedModel(pub String);

/// `frame · pose`, with `None` the identity (kept exact: no multiplication at all).
fn in_frame(frame: Option<Pose>, pose: Pose) -> Pose {
    frame.map_or(pose, |f| f * pose)
}

fn f64s(v: Vector) -> Vec3 {
    [f64::from(v.x), f64::from(v.y), f64::from(v.z)]
}

fn quat64(r: Rotation) -> Quat {
    [f64::from(r.w), f64::from(r.x), f64::from(r.y), f64::from(r.z)]
}

impl RapierSim {
    /// Builds `model` with `params` under `config`, at the model pose (`qpos0`, zero velocity).
    ///
    /// Supported structure: one body under the world, the root, with either a planar root (joints
    /// slide x, slide z, hinge y) or a free joint; one or more hinges in every other body that has
    /// joints (several become a chain of massless links, `joints`); and jointless bodies, welded
    /// to the body they hang from.
    pub fn new(
        model: Arc<ModelDesc>,
        params: &PhysParams,
        config: SimConfig,
    ) -> Result<Self, UnsupportedModel> {
        check_structure(&model)?;
        let inertials = compile_inertials(&model);
        let nbody = model.nbody();
        // Each body's pose in its weld root's frame, in f64 (the root's own is the identity).
        let mut in_weld = vec![Pose64::IDENTITY; nbody];
        for (k, b) in model.bodies.iter().enumerate() {
            if b.joints.is_empty() {
                in_weld[k + 1] = in_weld[b.parent].then(b.pos, b.quat);
            }
        }
        let weld_inertial = |root: usize| {
            let members: Vec<_> = (root..nbody)
                .filter(|&b| model.weld_root(b) == root)
                .map(|b| (params.inertial(&inertials[b], b), in_weld[b].pos, in_weld[b].quat))
                .collect();
            match members.as_slice() {
                [(one, _, _)] => *one,
                _ => weld_inertials(&members),
            }
        };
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
        let mut frames: Vec<Option<Pose>> = vec![None];
        let mut links = Vec::new();
        let mut world_poses = vec![Pose::IDENTITY];
        let mut dofs = Vec::with_capacity(model.nv());
        let mut free = Vec::new();
        let mut hinge_axes = vec![Vector::ZERO; model.nv()];
        let addresses: Vec<_> = model.joint_addresses().collect();
        let mut geom_id = 1u128;
        for (k, b) in model.bodies.iter().enumerate() {
            let id = k + 1;
            let in_parent = pose(b.pos, b.quat);
            let world_pose = world_poses[b.parent] * in_parent;
            let is_free = b.joints.first().is_some_and(|j| j.kind == JointKind::Free);
            let handle = if b.joints.is_empty() {
                // Welded: the parent's rapier body, this body's frame placed within it.
                frames.push(Some(in_frame(frames[b.parent], in_parent)));
                handles[b.parent]
            } else {
                let ins = weld_inertial(id);
                // A free root's rapier frame sits at its centre of mass: rapier integrates the
                // root frame's origin with the generalized linear velocity, which its dynamics
                // treat as the centre of mass's.
                let (frame, ipos) = if is_free {
                    let c = ins.ipos;
                    (Some(Pose::from_translation(-v3(c))), [0.0; 3])
                } else {
                    (None, ins.ipos)
                };
                frames.push(frame);
                let rapier_pose = frame.map_or(world_pose, |f| world_pose * f.inverse());
                let handle = w.bodies.insert(RigidBodyBuilder::dynamic().pose(rapier_pose).can_sleep(false));
                w.bodies[handle].set_additional_mass_properties(
                    MassProperties::with_principal_inertia_frame(
                        v3(ipos),
                        ins.mass as f32,
                        v3(ins.inertia),
                        q4(ins.iquat),
                    ),
                    true,
                );
                links.push(handle);
                handle
            };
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
                        .position(in_frame(frames[id], pose(g.pos, g.quat)))
                        .friction(friction)
                        .friction_combine_rule(CoefficientCombineRule::Max)
                        .user_data(geom_id)
                        .active_hooks(hooks),
                    handle,
                    &mut w.bodies,
                );
                geom_id += 1;
            }
            let first = addresses.iter().find(|a| a.body == id);
            if is_free {
                let a = first.expect("a free body has a joint");
                free.push(FreeSlot { body: id, index: 0, qpos: a.qpos, dof: a.dof });
            } else if let Some(a) = first {
                let joints = body_joints(&model, k, in_frame(frames[b.parent], in_parent))?;
                let n = joints.len();
                let (mut parent_link, mut joint_in_body) = (handles[b.parent], 0);
                for (i, joint) in joints.into_iter().enumerate() {
                    // Every link but the last is a massless, colliderless intermediate at the body
                    // frame (docs/physics.md §2.2).
                    let link = if i + 1 == n {
                        handle
                    } else {
                        let h =
                            w.bodies.insert(RigidBodyBuilder::dynamic().pose(world_pose).can_sleep(false));
                        links.push(h);
                        h
                    };
                    w.multibody_joints
                        .insert(parent_link, link, joint.data, true)
                        .ok_or_else(|| UnsupportedModel(format!("body {} closes a loop", b.name)))?;
                    for (within, (axis, x)) in joint.dof_axes.iter().zip(joint.axes_in_body).enumerate() {
                        dofs.push(DofSlot {
                            body: id,
                            joint: joint_in_body,
                            link,
                            parent_link,
                            axis: *axis,
                            within_link: within,
                            index: 0,
                            qpos: a.qpos + joint_in_body,
                            dof: a.dof + joint_in_body,
                        });
                        hinge_axes[a.dof + joint_in_body] = x;
                        joint_in_body += 1;
                    }
                    parent_link = link;
                }
            }
            handles.push(handle);
            world_poses.push(world_pose);
        }
        for h in &links {
            w.bodies[*h].recompute_mass_properties_from_colliders(&w.colliders);
        }
        let root = MultibodyJointHandle(handles[1].0);
        {
            let (mb, _) = w.multibody_joints.get_mut(root).ok_or_else(|| {
                UnsupportedModel(format!("root body {} has no jointed child", model.bodies[0].name))
            })?;
            mb.forward_kinematics(&w.bodies, true);
            mb.update_rigid_bodies(&mut w.bodies, true);
            mb.damping_mut().fill(0.0);
        }
        let qpos0 = model.qpos0();
        for slot in &mut dofs {
            let j = &model.bodies[slot.body - 1].joints[slot.joint];
            let (mb, link_id) = w.multibody_joints.get_mut(MultibodyJointHandle(slot.link.0)).expect("link");
            slot.index = mb.link(link_id).expect("link").assembly_id() + slot.within_link;
            mb.damping_mut()[slot.index] = params.dof_damping[slot.dof] as f32;
            mb.armature_mut()[slot.index] = j.armature as f32;
            if j.stiffness != 0.0 {
                let link = mb.link_mut(link_id).expect("link");
                link.joint.set_spring(slot.axis, j.stiffness as f32, (j.springref - qpos0[slot.qpos]) as f32);
            }
        }
        for slot in &mut free {
            let j = &model.bodies[slot.body - 1].joints[0];
            let (mb, link_id) =
                w.multibody_joints.get_mut(MultibodyJointHandle(handles[slot.body].0)).expect("link");
            slot.index = mb.link(link_id).expect("link").assembly_id();
            for i in 0..6 {
                mb.damping_mut()[slot.index + i] = params.dof_damping[slot.dof + i] as f32;
                mb.armature_mut()[slot.index + i] = j.armature as f32;
            }
        }
        let mut motors = Vec::with_capacity(model.motors.len());
        for (d, m) in model.motor_dofs().into_iter().zip(&model.motors) {
            let slot = dofs.iter().find(|s| s.dof == d).ok_or_else(|| {
                UnsupportedModel(format!("motor on joint {} is not a hinge or slide", m.joint))
            })?;
            motors.push(MotorSlot {
                child: slot.link,
                parent: slot.parent_link,
                axis: hinge_axes[d],
                gear: m.gear,
                ctrlrange: m.ctrlrange,
            });
        }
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
            geom_body: std::iter::once(0).chain(model.geoms().map(|(body, _)| body)).collect(),
            handles,
            frames,
            links,
            dofs,
            free,
            motors,
            qpos: qpos0.clone(),
            qvel: vec![0.0; model.nv()],
            ctrl: vec![0.0; model.motors.len()],
            qpos0,
            model,
        };
        sim.read_state();
        Ok(sim)
    }

    fn read_state(&mut self) {
        let w = &self.world;
        for slot in &self.dofs {
            let (mb, link_id) = w.multibody_joints.get(MultibodyJointHandle(slot.link.0)).expect("link");
            let coords = mb.link(link_id).expect("link").joint().coords();
            self.qpos[slot.qpos] = f64::from(coords[slot.axis]) + self.qpos0[slot.qpos];
            self.qvel[slot.dof] = f64::from(mb.generalized_velocity()[slot.index]);
        }
        for slot in &self.free {
            let (mb, _) =
                w.multibody_joints.get(MultibodyJointHandle(self.handles[slot.body].0)).expect("link");
            let gv = mb.generalized_velocity();
            let g = |i: usize| f64::from(gv[slot.index + i]);
            let (v_com, omega) = ([g(0), g(1), g(2)], [g(3), g(4), g(5)]);
            let p = *w.bodies[self.handles[slot.body]].position();
            let f = self.frames[slot.body].unwrap_or(Pose::IDENTITY);
            let (r, t) = (quat64(p.rotation), f64s(p.translation));
            // The MuJoCo body frame: its origin sits at `p · f.t`, its orientation is `p.r · f.r`.
            let offset = rotate(r, f64s(f.translation));
            let origin = add(t, offset);
            let q = quat_mul(r, quat64(f.rotation));
            self.qpos[slot.qpos..slot.qpos + 3].copy_from_slice(&origin);
            self.qpos[slot.qpos + 3..slot.qpos + 7].copy_from_slice(&q);
            // MuJoCo: the origin's velocity in the world frame, the angular velocity in the body's.
            let v_origin = add(v_com, cross(omega, offset));
            self.qvel[slot.dof..slot.dof + 3].copy_from_slice(&v_origin);
            self.qvel[slot.dof + 3..slot.dof + 6].copy_from_slice(&rotate(conj(q), omega));
        }
    }

    fn apply_motors(&mut self, ctrl: &[f64]) {
        for h in &self.links {
            self.world.bodies[*h].reset_torques(false);
        }
        for (m, &c) in self.motors.iter().zip(ctrl) {
            let tau = (m.gear * c.clamp(m.ctrlrange[0], m.ctrlrange[1])) as f32;
            let child = &mut self.world.bodies[m.child];
            let t = *child.rotation() * m.axis * tau;
            child.add_torque(t, false);
            self.world.bodies[m.parent].add_torque(-t, false);
        }
    }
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
            geom_body: self.geom_body.clone(),
            handles: self.handles.clone(),
            frames: self.frames.clone(),
            links: self.links.clone(),
            dofs: self.dofs.clone(),
            free: self.free.clone(),
            motors: self.motors.clone(),
            qpos0: self.qpos0.clone(),
            qpos: self.qpos.clone(),
            qvel: self.qvel.clone(),
            ctrl: self.ctrl.clone(),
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
        let w = &mut self.world;
        for slot in &self.free {
            // The rapier body is the MuJoCo body moved by its frame's inverse; its velocity is
            // the centre of mass's, with the angular velocity in the world frame.
            let norm = qpos[slot.qpos + 3..slot.qpos + 7].iter().map(|x| x * x).sum::<f64>().sqrt();
            let q: Quat = std::array::from_fn(|i| qpos[slot.qpos + 3 + i] / norm);
            let origin = [qpos[slot.qpos], qpos[slot.qpos + 1], qpos[slot.qpos + 2]];
            let f = self.frames[slot.body].unwrap_or(Pose::IDENTITY);
            let r = quat_mul(q, conj(quat64(f.rotation)));
            let offset = rotate(r, f64s(f.translation));
            let t = [origin[0] - offset[0], origin[1] - offset[1], origin[2] - offset[2]];
            w.bodies[self.handles[slot.body]].set_position(pose(t, r), false);
            let omega = rotate(q, [qvel[slot.dof + 3], qvel[slot.dof + 4], qvel[slot.dof + 5]]);
            let v_origin = [qvel[slot.dof], qvel[slot.dof + 1], qvel[slot.dof + 2]];
            let v_com = add(v_origin, cross(omega, [-offset[0], -offset[1], -offset[2]]));
            let (mb, _) = w.multibody_joints.get_mut(MultibodyJointHandle(self.handles[1].0)).expect("root");
            for (i, v) in v_com.iter().chain(&omega).enumerate() {
                mb.generalized_velocity_mut()[slot.index + i] = *v as f32;
            }
        }
        let mut disp = vec![0.0f32; self.model.nv()];
        for slot in &self.dofs {
            disp[slot.index] = (qpos[slot.qpos] - self.qpos0[slot.qpos]) as f32;
        }
        let (mb, _) = w.multibody_joints.get_mut(MultibodyJointHandle(self.handles[1].0)).expect("root link");
        mb.apply_displacements(&disp);
        for slot in &self.dofs {
            mb.generalized_velocity_mut()[slot.index] = qvel[slot.dof] as f32;
        }
        // With a free root, the root link takes the rigid body's pose set above.
        mb.forward_kinematics(&w.bodies, !self.free.is_empty());
        mb.update_rigid_bodies(&mut w.bodies, true);
        self.read_state();
        self.ctrl.fill(0.0);
        // MuJoCo keeps the quaternion as given (unnormalised) until the next step normalises it.
        for slot in &self.free {
            self.qpos[slot.qpos + 3..slot.qpos + 7].copy_from_slice(&qpos[slot.qpos + 3..slot.qpos + 7]);
        }
    }

    fn step(&mut self, ctrl: &[f64]) {
        self.ctrl.clear();
        self.ctrl.extend_from_slice(ctrl);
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

    fn ctrl(&self) -> &[f64] {
        &self.ctrl
    }

    fn contact_wrenches(&self) -> Vec<Wrench> {
        let w = &self.world;
        let dt = f64::from(self.integration.dt);
        contacts::contact_wrenches(&w.narrow_phase, &w.colliders, &self.geom_body, self.model.nbody(), dt)
    }

    fn xpos(&self, body: usize) -> Vec3 {
        if body == 0 {
            return [0.0; 3];
        }
        let p = self.world.bodies[self.handles[body]].position();
        match self.frames[body] {
            None => f64s(p.translation),
            Some(f) => add(f64s(p.translation), rotate(quat64(p.rotation), f64s(f.translation))),
        }
    }

    fn clone_box(&self) -> Box<dyn Physics> {
        Box::new(self.clone())
    }
}
