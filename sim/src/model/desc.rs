//! The project-native robot description: MuJoCo's model vocabulary (bodies, joints, geoms,
//! motors, options) in plain Rust data, engine-independent (docs/physics.md §1.4, §2.4).
//!
//! Conventions follow MJCF with `coordinate="local"` and `angle="radian"`: every body's `pos`/`quat`
//! is relative to its parent, joint and geom poses are relative to their body, quaternions are
//! `(w, x, y, z)`. Bodies are listed in MuJoCo's depth-first order, so body `k` of
//! [`ModelDesc::bodies`] is MuJoCo body id `k + 1` (id 0 is the world), joints and DOFs number in
//! body order, and geom id 0 is the floor.

use omrl_kernels::math;

/// A 3-vector in `f64`.
pub type Vec3 = [f64; 3];
/// A unit quaternion `(w, x, y, z)`.
pub type Quat = [f64; 4];

/// The identity rotation.
pub const QUAT_IDENTITY: Quat = [1.0, 0.0, 0.0, 0.0];

/// A whole robot: the world's floor, its bodies, its motors and the simulation options.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDesc {
    /// Model name (MJCF `<mujoco model=…>`).
    pub name: &'static str,
    /// Physics timestep in seconds (MJCF `<option timestep>`).
    pub timestep: f64,
    /// Physics steps per env step (the gym env's `frame_skip`).
    pub frame_skip: usize,
    /// Gravity, m/s².
    pub gravity: Vec3,
    /// The ground plane at `z = 0` (MuJoCo geom id 0).
    pub floor: Floor,
    /// Bodies in MuJoCo's depth-first order (id `k + 1` for entry `k`).
    pub bodies: Vec<BodyDesc>,
    /// Motors in MuJoCo's actuator order (the action order).
    pub motors: Vec<MotorDesc>,
    /// MJCF `settotalmass`: geom-derived masses and inertias are scaled so the total is this.
    pub total_mass: Option<f64>,
    /// MuJoCo's integrator and constraint softness in the reference model. Only the MuJoCo
    /// backend reads them; rapier's contacts and limits are set by its own integration
    /// parameters (docs/physics.md §2.2, §5).
    pub mujoco: MjOptions,
}

/// MuJoCo's numerical integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Semi-implicit Euler (MuJoCo's default; the cheetah).
    Euler,
    /// Fourth-order Runge–Kutta (hopper and walker).
    Rk4,
}

/// MuJoCo-only solver settings of a reference model (its `<option>` and `<default>` classes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MjOptions {
    /// `<option integrator>`.
    pub integrator: Integrator,
    /// `<option solver="PGS" iterations=…>` (the humanoid's); `None` is MuJoCo's default Newton
    /// solver with its default iterations.
    pub pgs_iterations: Option<usize>,
    /// Default geom `solimp`.
    pub geom_solimp: [f64; 3],
    /// Default geom `solref`.
    pub geom_solref: [f64; 2],
    /// Default geom `margin`.
    pub geom_margin: f64,
    /// Default joint `solimplimit`.
    pub limit_solimp: [f64; 3],
    /// Default joint `solreflimit`.
    pub limit_solref: [f64; 2],
}

impl MjOptions {
    /// MuJoCo's built-in defaults with the given integrator.
    pub fn defaults(integrator: Integrator) -> Self {
        Self {
            integrator,
            pgs_iterations: None,
            geom_solimp: [0.9, 0.95, 0.001],
            geom_solref: [0.02, 1.0],
            geom_margin: 0.0,
            limit_solimp: [0.9, 0.95, 0.001],
            limit_solref: [0.02, 1.0],
        }
    }
}

/// The infinite ground plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Floor {
    /// MuJoCo geom name.
    pub name: &'static str,
    /// Contact parameters.
    pub contact: Contact,
}

/// A rigid body, its joints to its parent and its geoms.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyDesc {
    /// MuJoCo body name.
    pub name: &'static str,
    /// Parent body id: 0 is the world, `k ≥ 1` is `bodies[k − 1]`.
    pub parent: usize,
    /// Body frame position in the parent frame.
    pub pos: Vec3,
    /// Body frame orientation in the parent frame.
    pub quat: Quat,
    /// Joints, in MJCF order (their DOFs are consecutive in that order).
    pub joints: Vec<JointDesc>,
    /// Geoms, in MJCF order; mass and inertia are derived from them (`inertiafromgeom`).
    pub geoms: Vec<GeomDesc>,
}

/// Joint type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Prismatic joint along `axis` (one DOF).
    Slide,
    /// Revolute joint about `axis` through `pos` (one DOF).
    Hinge,
    /// MuJoCo's free joint (the ant's root): 7 qpos, the body frame's world position and its
    /// orientation quaternion `(w, x, y, z)`, and 6 qvel, the body origin's linear velocity in
    /// the world frame and the angular velocity in the body frame (docs/physics.md §2.2). Only
    /// on a body whose parent is the world; `axis`, `pos`, `range`, springs and `ref` are unused.
    Free,
}

impl JointKind {
    /// Generalized coordinates of this kind (MuJoCo's `nq` contribution).
    pub fn nq(self) -> usize {
        match self {
            Self::Free => 7,
            Self::Slide | Self::Hinge => 1,
        }
    }

    /// Degrees of freedom of this kind (MuJoCo's `nv` contribution).
    pub fn nv(self) -> usize {
        match self {
            Self::Free => 6,
            Self::Slide | Self::Hinge => 1,
        }
    }
}

/// A joint with MuJoCo's passive parameters (one DOF, or six for a free joint).
#[derive(Debug, Clone, PartialEq)]
pub struct JointDesc {
    /// MuJoCo joint name.
    pub name: &'static str,
    /// Slide or hinge.
    pub kind: JointKind,
    /// Axis in the body frame (need not be normalised).
    pub axis: Vec3,
    /// Anchor in the body frame (hinges rotate about the axis through it).
    pub pos: Vec3,
    /// Limits `[lo, hi]` in radians or metres; `None` is unlimited.
    pub range: Option<[f64; 2]>,
    /// Viscous damping (N·m·s/rad or N·s/m).
    pub damping: f64,
    /// Spring stiffness towards `springref`.
    pub stiffness: f64,
    /// Spring rest position.
    pub springref: f64,
    /// Armature (reflected rotor inertia added to the DOF's diagonal).
    pub armature: f64,
    /// The joint's `ref`: qpos at which the body sits at its model pose (MuJoCo's `qpos0`).
    pub reference: f64,
}

impl JointDesc {
    /// A joint with no limit, damping, spring or armature; set what it has with struct update.
    pub fn new(name: &'static str, kind: JointKind, axis: Vec3) -> Self {
        Self {
            name,
            kind,
            axis,
            pos: [0.0; 3],
            range: None,
            damping: 0.0,
            stiffness: 0.0,
            springref: 0.0,
            armature: 0.0,
            reference: 0.0,
        }
    }
}

/// Geom shape with MuJoCo's `size` semantics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A capsule along the geom frame's z axis: radius and half-length of the cylinder part.
    Capsule {
        /// Radius.
        radius: f64,
        /// Half-length of the cylinder part.
        half_length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
}

/// MuJoCo contact parameters of one geom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// `(sliding, torsional, rolling)` friction; a contact uses the element-wise max of its geoms'.
    pub friction: Vec3,
    /// `contype` bitmask.
    pub contype: u32,
    /// `conaffinity` bitmask.
    pub conaffinity: u32,
    /// Contact dimensionality (1 frictionless, 3 with sliding friction); a pair uses the max.
    pub condim: u32,
}

/// A collision and mass-carrying shape attached to a body.
#[derive(Debug, Clone, PartialEq)]
pub struct GeomDesc {
    /// MuJoCo geom name.
    pub name: &'static str,
    /// Shape and size.
    pub shape: Shape,
    /// Geom frame position in the body frame.
    pub pos: Vec3,
    /// Geom frame orientation in the body frame.
    pub quat: Quat,
    /// Density for `inertiafromgeom` (kg/m³).
    pub density: f64,
    /// Contact parameters.
    pub contact: Contact,
}

impl GeomDesc {
    /// MJCF `fromto` capsule: the frame sits at the midpoint with its z axis along `from − to`
    /// (MuJoCo's `mjuu_z2quat` of that vector), half-length `|to − from| / 2`.
    pub fn capsule_fromto(name: &'static str, from: Vec3, to: Vec3, radius: f64, contact: Contact) -> Self {
        let d = [from[0] - to[0], from[1] - to[1], from[2] - to[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let mid = [(from[0] + to[0]) / 2.0, (from[1] + to[1]) / 2.0, (from[2] + to[2]) / 2.0];
        Self {
            name,
            shape: Shape::Capsule { radius, half_length: len / 2.0 },
            pos: mid,
            quat: z_to_vec(d),
            density: 1000.0,
            contact,
        }
    }

    /// MJCF capsule given by `pos`, `axisangle` and `size = (radius, half_length)`.
    pub fn capsule_axisangle(
        name: &'static str,
        pos: Vec3,
        axis: Vec3,
        angle: f64,
        size: [f64; 2],
        contact: Contact,
    ) -> Self {
        Self {
            name,
            shape: Shape::Capsule { radius: size[0], half_length: size[1] },
            pos,
            quat: axis_angle(axis, angle),
            density: 1000.0,
            contact,
        }
    }
}

/// Where a joint's state lives: its body and its first `qpos` and `qvel` indices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAddress<'a> {
    /// Body id (1-based; 0 is the world).
    pub body: usize,
    /// The joint.
    pub joint: &'a JointDesc,
    /// First `qpos` index (MuJoCo `jnt_qposadr`).
    pub qpos: usize,
    /// First `qvel` index (MuJoCo `jnt_dofadr`).
    pub dof: usize,
}

/// A motor actuator: `force = gear · clip(ctrl, ctrlrange)` on one joint.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorDesc {
    /// Name of the driven joint.
    pub joint: &'static str,
    /// Gear ratio.
    pub gear: f64,
    /// Control range.
    pub ctrlrange: [f64; 2],
}

/// The quaternion of a rotation by `angle` about `axis` (normalised here).
pub fn axis_angle(axis: Vec3, angle: f64) -> Quat {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let (s, c) = (math::sin(angle / 2.0), math::cos(angle / 2.0));
    [c, s * axis[0] / n, s * axis[1] / n, s * axis[2] / n]
}

/// MuJoCo's `mjuu_z2quat`: the minimal rotation taking `+z` to the direction of `v`.
pub fn z_to_vec(v: Vec3) -> Quat {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let v = [v[0] / n, v[1] / n, v[2] / n];
    let mut axis = [-v[1], v[0], 0.0]; // z × v
    let s = (axis[0] * axis[0] + axis[1] * axis[1]).sqrt();
    if s < 1e-10 {
        axis = [1.0, 0.0, 0.0];
    } else {
        axis = [axis[0] / s, axis[1] / s, 0.0];
    }
    let ang = math::atan2(s, v[2]);
    let (sh, ch) = (math::sin(ang / 2.0), math::cos(ang / 2.0));
    [ch, sh * axis[0], sh * axis[1], sh * axis[2]]
}

impl ModelDesc {
    /// Number of bodies including the world (MuJoCo's `nbody`).
    pub fn nbody(&self) -> usize {
        self.bodies.len() + 1
    }

    /// Number of geoms including the floor (MuJoCo's `ngeom`).
    pub fn ngeom(&self) -> usize {
        1 + self.bodies.iter().map(|b| b.geoms.len()).sum::<usize>()
    }

    /// Number of DOFs (MuJoCo's `nv`; a free joint has 6).
    pub fn nv(&self) -> usize {
        self.joints().map(|(_, j)| j.kind.nv()).sum()
    }

    /// Number of generalized coordinates (MuJoCo's `nq`; a free joint has 7, so `nq = nv + 1` per
    /// free joint).
    pub fn nq(&self) -> usize {
        self.joints().map(|(_, j)| j.kind.nq()).sum()
    }

    /// Every joint with its body id and its first `qpos` and `qvel` addresses (MuJoCo's
    /// `jnt_qposadr`, `jnt_dofadr`), in joint order.
    pub fn joint_addresses(&self) -> impl Iterator<Item = JointAddress<'_>> {
        self.joints().scan((0, 0), |(q, d), (body, joint)| {
            let a = JointAddress { body, joint, qpos: *q, dof: *d };
            *q += joint.kind.nq();
            *d += joint.kind.nv();
            Some(a)
        })
    }

    /// Env dt: `timestep · frame_skip`.
    pub fn dt(&self) -> f64 {
        self.timestep * self.frame_skip as f64
    }

    /// Every joint with its body id, in DOF order.
    pub fn joints(&self) -> impl Iterator<Item = (usize, &JointDesc)> {
        self.bodies.iter().enumerate().flat_map(|(k, b)| b.joints.iter().map(move |j| (k + 1, j)))
    }

    /// Every body geom with its body id, in geom-id order starting at 1.
    pub fn geoms(&self) -> impl Iterator<Item = (usize, &GeomDesc)> {
        self.bodies.iter().enumerate().flat_map(|(k, b)| b.geoms.iter().map(move |g| (k + 1, g)))
    }

    /// The (first) DOF index of joint `name`: its `qvel` address.
    pub fn dof_of(&self, name: &str) -> Option<usize> {
        self.joint_addresses().find(|a| a.joint.name == name).map(|a| a.dof)
    }

    /// The (first) `qpos` address of joint `name`.
    pub fn qpos_of(&self, name: &str) -> Option<usize> {
        self.joint_addresses().find(|a| a.joint.name == name).map(|a| a.qpos)
    }

    /// MuJoCo's `qpos0` (length nq): every slide's and hinge's `ref`, and for a free joint the
    /// body's model position and orientation (its `pos` and `quat` in the world).
    pub fn qpos0(&self) -> Vec<f64> {
        let mut q = Vec::with_capacity(self.nq());
        for (b, j) in self.joints() {
            match j.kind {
                JointKind::Free => {
                    let body = &self.bodies[b - 1];
                    q.extend_from_slice(&body.pos);
                    q.extend_from_slice(&body.quat);
                }
                JointKind::Slide | JointKind::Hinge => q.push(j.reference),
            }
        }
        q
    }

    /// MuJoCo's `body_weldid`: the nearest body at or above `b` that has a joint (0, the world,
    /// if none). A jointless body is welded to it and moves with it.
    pub fn weld_root(&self, mut b: usize) -> usize {
        while b != 0 && self.bodies[b - 1].joints.is_empty() {
            b = self.bodies[b - 1].parent;
        }
        b
    }

    /// The DOF each motor drives, in actuator order.
    ///
    /// # Panics
    /// If a motor names a joint the model lacks (a description bug).
    pub fn motor_dofs(&self) -> Vec<usize> {
        self.motors
            .iter()
            .map(|m| self.dof_of(m.joint).unwrap_or_else(|| panic!("motor on unknown joint {}", m.joint)))
            .collect()
    }

    /// The body id of body `name` (0 is `"world"`).
    pub fn body_id(&self, name: &str) -> Option<usize> {
        if name == "world" {
            return Some(0);
        }
        self.bodies.iter().position(|b| b.name == name).map(|k| k + 1)
    }

    /// The body id and contact parameters of geom `g` (0 = floor, on the world).
    ///
    /// # Panics
    /// If `g >= ngeom()`.
    pub fn geom_contact(&self, g: usize) -> (usize, Contact) {
        if g == 0 {
            return (0, self.floor.contact);
        }
        self.geoms().nth(g - 1).map(|(b, geom)| (b, geom.contact)).expect("geom id out of range")
    }

    /// Whether a contact between geoms `g1` and `g2` is frictionless: MuJoCo gives a pair the
    /// larger of the two `condim`s, and `condim` 1 has no friction.
    pub fn pair_is_frictionless(&self, g1: usize, g2: usize) -> bool {
        self.geom_contact(g1).1.condim.max(self.geom_contact(g2).1.condim) == 1
    }

    /// Whether MuJoCo would collide geoms `g1` and `g2` (ids, floor = 0): the contype/conaffinity
    /// OR-rule, never within one body, and never between a body and its parent unless the parent
    /// is the world (MuJoCo's default `filterparent`). As in MuJoCo, bodies count by their weld
    /// ([`ModelDesc::weld_root`]): jointless bodies belong to the body they are welded to.
    pub fn geoms_collide(&self, g1: usize, g2: usize) -> bool {
        let ((b1, c1), (b2, c2)) = (self.geom_contact(g1), self.geom_contact(g2));
        let (w1, w2) = (self.weld_root(b1), self.weld_root(b2));
        if w1 == w2 {
            return false;
        }
        let parent = |w: usize| if w == 0 { 0 } else { self.weld_root(self.bodies[w - 1].parent) };
        let adjacent = (w1 != 0 && w2 != 0) && (parent(w1) == w2 || parent(w2) == w1);
        let affinity = (c1.contype & c2.conaffinity) != 0 || (c2.contype & c1.conaffinity) != 0;
        affinity && !adjacent
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance
mod tests {
    use super::*;

    #[test]
    fn z_to_vec_matches_mujoco_quaternions() {
        // MuJoCo 4.0.1 compiled geom_quat of the cheetah torso (fromto −x→+x) and the hopper
        // foot; a `from − to` along +z gives the identity.
        let q = z_to_vec([-1.0, 0.0, 0.0]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q[0] - h).abs() < 1e-15 && (q[2] + h).abs() < 1e-15 && q[1] == 0.0 && q[3] == 0.0);
        assert_eq!(z_to_vec([0.0, 0.0, 0.4]), QUAT_IDENTITY);
        let q = z_to_vec([0.0, 0.0, -1.0]);
        assert!((q[0]).abs() < 1e-15 && (q[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn axis_angle_is_normalised() {
        let q = axis_angle([0.0, 2.0, 0.0], 0.87);
        assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-15);
        assert!((q[2] - (0.435f64).sin()).abs() < 1e-15);
    }
}
