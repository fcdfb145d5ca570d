//! The robots of the reference, written from the MuJoCo models the CSRO runs used (the models as
//! docs/physics.md §1.2 lists them; docs/families.md §1.2, §1.3, §1.5, §1.6; docs/physics.md §1.4):
//! the three planar walkers, the ant and (in `humanoid`) the humanoid.
//!
//! Hopper and walker come from rand_param_envs' XMLs, which use `coordinate="global"`; here they
//! are converted to local coordinates. Global coordinates leave body frame origins free, so each is
//! placed where the XML's body `pos` puts it (the foot's `pos="0.13/2 0 0.1"` read as 0.065): the
//! dynamics depend only on joint anchors and geoms, which are exact. Angles are in radians.

use super::desc::{
    BodyDesc, Contact, Floor, GeomDesc, Integrator, JointDesc, JointKind, MjOptions, ModelDesc, MotorDesc,
    QUAT_IDENTITY, Shape, Vec3,
};

mod humanoid;
pub use humanoid::humanoid;

const Y: Vec3 = [0.0, 1.0, 0.0];
const MINUS_Y: Vec3 = [0.0, -1.0, 0.0];

/// rootx (slide x), rootz (slide z, `ref`) and rooty (hinge y): the planar root of every walker.
fn planar_root(z_ref: f64) -> Vec<JointDesc> {
    vec![
        JointDesc::new("rootx", JointKind::Slide, [1.0, 0.0, 0.0]),
        JointDesc { reference: z_ref, ..JointDesc::new("rootz", JointKind::Slide, [0.0, 0.0, 1.0]) },
        JointDesc::new("rooty", JointKind::Hinge, Y),
    ]
}

fn body(
    name: &'static str,
    parent: usize,
    pos: Vec3,
    joints: Vec<JointDesc>,
    geoms: Vec<GeomDesc>,
) -> BodyDesc {
    BodyDesc { name, parent, pos, quat: QUAT_IDENTITY, joints, geoms }
}

fn motors(joints: &[&'static str], gear: &[f64]) -> Vec<MotorDesc> {
    joints.iter().zip(gear).map(|(&joint, &gear)| MotorDesc { joint, gear, ctrlrange: [-1.0, 1.0] }).collect()
}

/// Half-cheetah: gym 0.15.7 `half_cheetah.xml` (timestep 0.01, frame skip 5, `settotalmass` 14).
pub fn half_cheetah() -> ModelDesc {
    let c = Contact { friction: [0.4, 0.1, 0.1], contype: 1, conaffinity: 0, condim: 3 };
    // Joint defaults: armature 0.1, damping 0.01, stiffness 8, limited; each leg joint overrides
    // damping and stiffness.
    let hinge = |name, range: [f64; 2], damping, stiffness| JointDesc {
        range: Some(range),
        damping,
        stiffness,
        armature: 0.1,
        ..JointDesc::new(name, JointKind::Hinge, Y)
    };
    let capsule = |name, pos, angle, size| GeomDesc::capsule_axisangle(name, pos, Y, angle, size, c);
    ModelDesc {
        name: "cheetah",
        timestep: 0.01,
        frame_skip: 5,
        gravity: [0.0, 0.0, -9.81],
        floor: Floor { name: "floor", contact: Contact { conaffinity: 1, ..c } },
        bodies: vec![
            body(
                "torso",
                0,
                [0.0, 0.0, 0.7],
                planar_root(0.0),
                vec![
                    GeomDesc::capsule_fromto("torso", [-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], 0.046, c),
                    capsule("head", [0.6, 0.0, 0.1], 0.87, [0.046, 0.15]),
                ],
            ),
            body(
                "bthigh",
                1,
                [-0.5, 0.0, 0.0],
                vec![hinge("bthigh", [-0.52, 1.05], 6.0, 240.0)],
                vec![capsule("bthigh", [0.1, 0.0, -0.13], -3.8, [0.046, 0.145])],
            ),
            body(
                "bshin",
                2,
                [0.16, 0.0, -0.25],
                vec![hinge("bshin", [-0.785, 0.785], 4.5, 180.0)],
                vec![capsule("bshin", [-0.14, 0.0, -0.07], -2.03, [0.046, 0.15])],
            ),
            body(
                "bfoot",
                3,
                [-0.28, 0.0, -0.14],
                vec![hinge("bfoot", [-0.4, 0.785], 3.0, 120.0)],
                vec![capsule("bfoot", [0.03, 0.0, -0.097], -0.27, [0.046, 0.094])],
            ),
            body(
                "fthigh",
                1,
                [0.5, 0.0, 0.0],
                vec![hinge("fthigh", [-1.0, 0.7], 4.5, 180.0)],
                vec![capsule("fthigh", [-0.07, 0.0, -0.12], 0.52, [0.046, 0.133])],
            ),
            body(
                "fshin",
                5,
                [-0.14, 0.0, -0.24],
                vec![hinge("fshin", [-1.2, 0.87], 3.0, 120.0)],
                vec![capsule("fshin", [0.065, 0.0, -0.09], -0.6, [0.046, 0.106])],
            ),
            body(
                "ffoot",
                6,
                [0.13, 0.0, -0.18],
                vec![hinge("ffoot", [-0.5, 0.5], 1.5, 60.0)],
                vec![capsule("ffoot", [0.045, 0.0, -0.07], -0.6, [0.046, 0.07])],
            ),
        ],
        motors: motors(
            &["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"],
            &[120.0, 90.0, 60.0, 120.0, 60.0, 30.0],
        ),
        total_mass: Some(14.0),
        mujoco: MjOptions {
            geom_solimp: [0.0, 0.8, 0.01],
            limit_solimp: [0.0, 0.8, 0.03],
            ..MjOptions::defaults(Integrator::Euler)
        },
    }
}

/// One leg of the rand_param_envs hopper/walker: thigh, leg and foot bodies hanging from body
/// `parent`, with ids `first`, `first + 1`, `first + 2`. `foot_x` is the foot body's x (0.065
/// hopper, 0.1 walker), `foot_from`/`foot_to` the foot capsule's global x extent.
struct Leg {
    names: [&'static str; 3],
    joints: [&'static str; 3],
    geoms: [&'static str; 3],
    foot_x: f64,
    foot_extent: [f64; 2],
    friction: [f64; 3],
}

/// Hinge defaults and contact parameters shared by a leg's joints and geoms.
struct LegStyle {
    armature: f64,
    damping: f64,
    contact: Contact,
}

fn leg(parent: usize, first: usize, l: &Leg, s: &LegStyle) -> Vec<BodyDesc> {
    let deg = std::f64::consts::PI / 180.0;
    let hinge = |name, pos: Vec3, range_deg: [f64; 2]| JointDesc {
        pos,
        range: Some([range_deg[0] * deg, range_deg[1] * deg]),
        damping: s.damping,
        armature: s.armature,
        ..JointDesc::new(name, JointKind::Hinge, MINUS_Y)
    };
    let c = |f: f64| Contact { friction: [f, s.contact.friction[1], s.contact.friction[2]], ..s.contact };
    // Global z: thigh joint 1.05, leg body 0.35, leg joint 0.6, foot joint/capsule 0.1.
    vec![
        body(
            l.names[0],
            parent,
            [0.0, 0.0, -0.2],
            vec![hinge(l.joints[0], [0.0; 3], [-150.0, 0.0])],
            vec![GeomDesc::capsule_fromto(l.geoms[0], [0.0; 3], [0.0, 0.0, -0.45], 0.05, c(l.friction[0]))],
        ),
        body(
            l.names[1],
            first,
            [0.0, 0.0, -0.7],
            vec![hinge(l.joints[1], [0.0, 0.0, 0.25], [-150.0, 0.0])],
            vec![GeomDesc::capsule_fromto(
                l.geoms[1],
                [0.0, 0.0, 0.25],
                [0.0, 0.0, -0.25],
                0.04,
                c(l.friction[1]),
            )],
        ),
        body(
            l.names[2],
            first + 1,
            [l.foot_x, 0.0, -0.25],
            vec![hinge(l.joints[2], [-l.foot_x, 0.0, 0.0], [-45.0, 45.0])],
            vec![GeomDesc::capsule_fromto(
                l.geoms[2],
                [l.foot_extent[0] - l.foot_x, 0.0, 0.0],
                [l.foot_extent[1] - l.foot_x, 0.0, 0.0],
                0.06,
                c(l.friction[2]),
            )],
        ),
    ]
}

fn walker_torso(friction: Vec3, contact: Contact) -> BodyDesc {
    body(
        "torso",
        0,
        [0.0, 0.0, 1.25],
        planar_root(1.25),
        vec![GeomDesc::capsule_fromto(
            "torso_geom",
            [0.0, 0.0, 0.2],
            [0.0, 0.0, -0.2],
            0.05,
            Contact { friction, ..contact },
        )],
    )
}

/// Hopper of rand_param_envs (`hopper.xml`: timestep 0.004, frame skip 4 → dt 0.016, gear 200,
/// body geoms condim 1 with self-collision, foot friction 2.0).
pub fn hopper() -> ModelDesc {
    let contact = Contact { friction: [1.0, 0.005, 0.0001], contype: 1, conaffinity: 1, condim: 1 };
    let style = LegStyle { armature: 1.0, damping: 1.0, contact };
    let leg_desc = Leg {
        names: ["thigh", "leg", "foot"],
        joints: ["thigh_joint", "leg_joint", "foot_joint"],
        geoms: ["thigh_geom", "leg_geom", "foot_geom"],
        foot_x: 0.065,
        foot_extent: [-0.13, 0.26],
        friction: [0.9, 0.9, 2.0],
    };
    let mut bodies = vec![walker_torso([0.9, 0.005, 0.0001], contact)];
    bodies.extend(leg(1, 2, &leg_desc, &style));
    ModelDesc {
        name: "hopper",
        timestep: 0.004,
        frame_skip: 4,
        gravity: [0.0, 0.0, -9.81],
        floor: Floor { name: "floor", contact: Contact { condim: 3, ..contact } },
        bodies,
        motors: motors(&["thigh_joint", "leg_joint", "foot_joint"], &[200.0; 3]),
        total_mass: None,
        mujoco: MjOptions {
            geom_solimp: [0.8, 0.8, 0.01],
            geom_margin: 0.001,
            ..MjOptions::defaults(Integrator::Rk4)
        },
    }
}

/// Walker2d of rand_param_envs (`walker2d.xml`: timestep 0.004, frame skip 4 → dt 0.016, gear
/// 100, no self-collision, left foot friction 1.9).
pub fn walker2d() -> ModelDesc {
    let contact = Contact { friction: [0.7, 0.1, 0.1], contype: 1, conaffinity: 0, condim: 3 };
    let style = LegStyle { armature: 0.01, damping: 0.1, contact };
    let right = Leg {
        names: ["thigh", "leg", "foot"],
        joints: ["thigh_joint", "leg_joint", "foot_joint"],
        geoms: ["thigh_geom", "leg_geom", "foot_geom"],
        foot_x: 0.1,
        foot_extent: [0.0, 0.2],
        friction: [0.9, 0.9, 0.9],
    };
    let left = Leg {
        names: ["thigh_left", "leg_left", "foot_left"],
        joints: ["thigh_left_joint", "leg_left_joint", "foot_left_joint"],
        geoms: ["thigh_left_geom", "leg_left_geom", "foot_left_geom"],
        friction: [0.9, 0.9, 1.9],
        ..right
    };
    let mut bodies = vec![walker_torso([0.9, 0.1, 0.1], contact)];
    bodies.extend(leg(1, 2, &right, &style));
    bodies.extend(leg(1, 5, &left, &style));
    ModelDesc {
        name: "walker2d",
        timestep: 0.004,
        frame_skip: 4,
        gravity: [0.0, 0.0, -9.81],
        floor: Floor { name: "floor", contact: Contact { conaffinity: 1, ..contact } },
        bodies,
        motors: motors(
            &[
                "thigh_joint",
                "leg_joint",
                "foot_joint",
                "thigh_left_joint",
                "leg_left_joint",
                "foot_left_joint",
            ],
            &[100.0; 6],
        ),
        total_mass: None,
        mujoco: MjOptions::defaults(Integrator::Rk4),
    }
}

/// One ant leg: its welded, hip and foot bodies, its hip and ankle joints, its three capsules,
/// the ankle's axis and range (degrees), and the xy signs of the diagonal it points along.
struct AntLeg {
    bodies: [&'static str; 3],
    joints: [&'static str; 2],
    geoms: [&'static str; 3],
    ankle_axis: Vec3,
    ankle_range: [f64; 2],
    direction: [f64; 2],
}

/// The ant of the CSRO repository (`rlkit/envs/mujoco/assets/ant.xml`, gym's ant with two visual
/// sites; docs/families.md §1.3, docs/physics.md §1.4): a sphere torso on a free joint and four
/// legs. Each leg is a jointless `*_leg` body welded to the torso (its capsule sticks out
/// diagonally), an `aux_k` body with the hip hinge (about z, ±30°) and a foot body with the ankle
/// hinge (about a horizontal diagonal, 30..70° or −70..−30°). The XML leaves the foot bodies
/// unnamed; here they are `*_foot`.
///
/// Defaults of the XML: joints armature 1, damping 1, limited; geoms density 5, friction
/// (1, 0.5, 0.5), condim 3, contype 1, conaffinity 0 (so body geoms touch only the floor, whose
/// conaffinity is 1 and which inherits the same friction), margin 0.01. The root joint has no
/// armature or damping. Timestep 0.01 with RK4, frame skip 5; 8 motors of gear 150 in the XML's
/// order hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3. Angles in radians.
pub fn ant() -> ModelDesc {
    let c = Contact { friction: [1.0, 0.5, 0.5], contype: 1, conaffinity: 0, condim: 3 };
    let deg = std::f64::consts::PI / 180.0;
    let hinge = |name, axis: Vec3, range_deg: [f64; 2]| JointDesc {
        range: Some([range_deg[0] * deg, range_deg[1] * deg]),
        damping: 1.0,
        armature: 1.0,
        ..JointDesc::new(name, JointKind::Hinge, axis)
    };
    let capsule =
        |name, to: Vec3| GeomDesc { density: 5.0, ..GeomDesc::capsule_fromto(name, [0.0; 3], to, 0.08, c) };
    let legs = [
        AntLeg {
            bodies: ["front_left_leg", "aux_1", "front_left_foot"],
            joints: ["hip_1", "ankle_1"],
            geoms: ["aux_1_geom", "left_leg_geom", "left_ankle_geom"],
            ankle_axis: [-1.0, 1.0, 0.0],
            ankle_range: [30.0, 70.0],
            direction: [1.0, 1.0],
        },
        AntLeg {
            bodies: ["front_right_leg", "aux_2", "front_right_foot"],
            joints: ["hip_2", "ankle_2"],
            geoms: ["aux_2_geom", "right_leg_geom", "right_ankle_geom"],
            ankle_axis: [1.0, 1.0, 0.0],
            ankle_range: [-70.0, -30.0],
            direction: [-1.0, 1.0],
        },
        AntLeg {
            bodies: ["back_leg", "aux_3", "back_foot"],
            joints: ["hip_3", "ankle_3"],
            geoms: ["aux_3_geom", "back_leg_geom", "third_ankle_geom"],
            ankle_axis: [-1.0, 1.0, 0.0],
            ankle_range: [-70.0, -30.0],
            direction: [-1.0, -1.0],
        },
        AntLeg {
            bodies: ["right_back_leg", "aux_4", "right_back_foot"],
            joints: ["hip_4", "ankle_4"],
            geoms: ["aux_4_geom", "rightback_leg_geom", "fourth_ankle_geom"],
            ankle_axis: [1.0, 1.0, 0.0],
            ankle_range: [30.0, 70.0],
            direction: [1.0, -1.0],
        },
    ];
    let torso = BodyDesc {
        name: "torso",
        parent: 0,
        pos: [0.0, 0.0, 0.75],
        quat: QUAT_IDENTITY,
        joints: vec![JointDesc::new("root", JointKind::Free, [0.0, 0.0, 1.0])],
        geoms: vec![GeomDesc {
            name: "torso_geom",
            shape: Shape::Sphere { radius: 0.25 },
            pos: [0.0; 3],
            quat: QUAT_IDENTITY,
            density: 5.0,
            contact: c,
        }],
    };
    let mut bodies = vec![torso];
    for leg in &legs {
        let first = bodies.len() + 1;
        let [sx, sy] = leg.direction;
        let d = |l: f64| [sx * l, sy * l, 0.0];
        bodies.push(body(leg.bodies[0], 1, [0.0; 3], vec![], vec![capsule(leg.geoms[0], d(0.2))]));
        bodies.push(body(
            leg.bodies[1],
            first,
            d(0.2),
            vec![hinge(leg.joints[0], [0.0, 0.0, 1.0], [-30.0, 30.0])],
            vec![capsule(leg.geoms[1], d(0.2))],
        ));
        bodies.push(body(
            leg.bodies[2],
            first + 1,
            d(0.2),
            vec![hinge(leg.joints[1], leg.ankle_axis, leg.ankle_range)],
            vec![capsule(leg.geoms[2], d(0.4))],
        ));
    }
    ModelDesc {
        name: "ant",
        timestep: 0.01,
        frame_skip: 5,
        gravity: [0.0, 0.0, -9.81],
        floor: Floor { name: "floor", contact: Contact { conaffinity: 1, ..c } },
        bodies,
        motors: motors(
            &["hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3"],
            &[150.0; 8],
        ),
        total_mass: None,
        mujoco: MjOptions { geom_margin: 0.01, ..MjOptions::defaults(Integrator::Rk4) },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_match_the_reference_models() {
        // docs/families.md §1.2, §1.5, §1.6: nbody / ngeom / nv.
        for (m, nbody, ngeom, nv, nu) in
            [(half_cheetah(), 8, 9, 9, 6), (hopper(), 5, 5, 6, 3), (walker2d(), 8, 8, 9, 6)]
        {
            assert_eq!((m.nbody(), m.ngeom(), m.nv(), m.motors.len()), (nbody, ngeom, nv, nu), "{}", m.name);
            assert_eq!(m.motor_dofs(), (3..3 + nu).collect::<Vec<_>>());
        }
        assert!((hopper().dt() - 0.016).abs() < 1e-15 && (half_cheetah().dt() - 0.05).abs() < 1e-15);
        assert_eq!(hopper().qpos0(), vec![0.0, 1.25, 0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn ant_sizes_addresses_and_welds_match_the_reference_model() {
        // docs/families.md §1.3: nq 15, nv 14, 14 bodies and 14 geoms with the world and floor.
        let m = ant();
        assert_eq!((m.nbody(), m.ngeom(), m.nq(), m.nv(), m.motors.len()), (14, 14, 15, 14, 8));
        assert!((m.dt() - 0.05).abs() < 1e-15);
        let mut qpos0 = vec![0.0, 0.0, 0.75, 1.0, 0.0, 0.0, 0.0];
        qpos0.extend([0.0; 8]);
        assert_eq!(m.qpos0(), qpos0);
        // Actuator order hip_4, ankle_4, hip_1, …: MuJoCo's actuator_trnid 7, 8, 1, …, 6 are
        // joints; as DOFs (after the root's 6) and as qpos addresses (after its 7):
        assert_eq!(m.motor_dofs(), vec![12, 13, 6, 7, 8, 9, 10, 11]);
        assert_eq!(
            (m.qpos_of("hip_1"), m.qpos_of("ankle_4"), m.dof_of("root")),
            (Some(7), Some(14), Some(0))
        );
        // MuJoCo's body_weldid: the `*_leg` bodies (2, 5, 8, 11) are welded to the torso.
        let welds: Vec<usize> = (0..m.nbody()).map(|b| m.weld_root(b)).collect();
        assert_eq!(welds, vec![0, 1, 1, 3, 4, 1, 6, 7, 1, 9, 10, 1, 12, 13]);
        // Masses from the geoms at density 5: 0.9109 kg in all.
        let total: f64 = crate::model::inertia::compile_inertials(&m).iter().map(|i| i.mass).sum();
        assert!((total - 0.9108800827073915).abs() < 1e-12, "{total}");
    }

    #[test]
    fn ant_geoms_touch_only_the_floor() {
        let m = ant();
        for g in 1..m.ngeom() {
            assert!(m.geoms_collide(0, g) && m.geoms_collide(g, 0), "floor–{g}");
            for h in 1..m.ngeom() {
                assert!(!m.geoms_collide(g, h), "{g}–{h}");
            }
        }
        // With every conaffinity set, the weld rule would still keep the torso's geoms, its welded
        // `*_leg` capsules and the hip bodies (children of the weld) apart, as MuJoCo does.
        let mut all = m.clone();
        for b in &mut all.bodies {
            for g in &mut b.geoms {
                g.contact.conaffinity = 1;
            }
        }
        assert!(!all.geoms_collide(1, 2) && !all.geoms_collide(2, 5) && !all.geoms_collide(2, 3));
        assert!(!all.geoms_collide(1, 3) && all.geoms_collide(1, 4) && all.geoms_collide(4, 7));
    }

    #[test]
    fn contact_filtering_follows_mujoco() {
        let w = walker2d();
        // Body geoms touch only the floor (conaffinity 0).
        assert!(w.geoms_collide(0, 4) && w.geoms_collide(7, 0));
        assert!(!w.geoms_collide(4, 7) && !w.geoms_collide(1, 4));
        // Hopper: conaffinity 1 everywhere, minus same body and parent–child pairs.
        let h = hopper();
        assert!(h.geoms_collide(0, 1) && h.geoms_collide(2, 4) && h.geoms_collide(1, 3));
        assert!(!h.geoms_collide(1, 2) && !h.geoms_collide(3, 4) && !h.geoms_collide(2, 2));
        // condim: body geoms 1, floor 3; a pair takes the max.
        assert!(
            h.pair_is_frictionless(2, 4) && !h.pair_is_frictionless(0, 4) && !w.pair_is_frictionless(4, 7)
        );
    }
}
