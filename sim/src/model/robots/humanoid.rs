//! The humanoid of gym 0.15.7's `humanoid.xml`, the model Humanoid-Dir loads (docs/families.md
//! §1.4, docs/physics.md §1.4), in local coordinates and radians.
//!
//! The one value taken against the older copy of that XML is `left_hip_y`'s range: −110..20° (gym
//! 0.15.7) rather than −120..20°. The two fixed tendons (hip_y–knee on each leg) are left out:
//! with no range, stiffness or actuator they exert no force. Body quaternions are normalised here,
//! as MuJoCo's compiler does.

use super::super::desc::{
    BodyDesc, Contact, Floor, GeomDesc, Integrator, JointDesc, JointKind, MjOptions, ModelDesc, MotorDesc,
    QUAT_IDENTITY, Shape, Vec3,
};

/// The humanoid: free root on the torso at 1.4 m, 13 bodies, 17 hinges, 17 motors in `[-0.4, 0.4]`.
pub fn humanoid() -> ModelDesc {
    // Body geoms: MuJoCo's default friction, condim 1 (frictionless among themselves), and
    // contype/conaffinity 1, so non-adjacent bodies collide.
    let c = Contact { friction: [1.0, 0.005, 0.0001], contype: 1, conaffinity: 1, condim: 1 };
    let deg = std::f64::consts::PI / 180.0;
    let hinge =
        |name, axis: Vec3, pos: Vec3, range: [f64; 2], armature: f64, damping: f64, stiffness: f64| {
            JointDesc {
                pos,
                range: Some([range[0] * deg, range[1] * deg]),
                damping,
                stiffness,
                armature,
                ..JointDesc::new(name, JointKind::Hinge, axis)
            }
        };
    let capsule =
        |name, from: Vec3, to: Vec3, radius: f64| GeomDesc::capsule_fromto(name, from, to, radius, c);
    let sphere = |name, pos: Vec3, radius: f64| GeomDesc {
        name,
        shape: Shape::Sphere { radius },
        pos,
        quat: QUAT_IDENTITY,
        density: 1000.0,
        contact: c,
    };
    let n = (1.0f64 + 0.002 * 0.002).sqrt();
    let tilt = [1.0 / n, 0.0, -0.002 / n, 0.0];
    let body = |name, parent, pos, quat, joints, geoms| BodyDesc { name, parent, pos, quat, joints, geoms };
    let o = [0.0; 3];
    let bodies = vec![
        body(
            "torso",
            0,
            [0.0, 0.0, 1.4],
            QUAT_IDENTITY,
            vec![JointDesc::new("root", JointKind::Free, [0.0, 0.0, 1.0])],
            vec![
                capsule("torso1", [0.0, -0.07, 0.0], [0.0, 0.07, 0.0], 0.07),
                sphere("head", [0.0, 0.0, 0.19], 0.09),
                capsule("uwaist", [-0.01, -0.06, -0.12], [-0.01, 0.06, -0.12], 0.06),
            ],
        ),
        body(
            "lwaist",
            1,
            [-0.01, 0.0, -0.26],
            tilt,
            vec![
                hinge("abdomen_z", [0.0, 0.0, 1.0], [0.0, 0.0, 0.065], [-45.0, 45.0], 0.02, 5.0, 20.0),
                hinge("abdomen_y", [0.0, 1.0, 0.0], [0.0, 0.0, 0.065], [-75.0, 30.0], 0.02, 5.0, 10.0),
            ],
            vec![capsule("lwaist", [0.0, -0.06, 0.0], [0.0, 0.06, 0.0], 0.06)],
        ),
        body(
            "pelvis",
            2,
            [0.0, 0.0, -0.165],
            tilt,
            vec![hinge("abdomen_x", [1.0, 0.0, 0.0], [0.0, 0.0, 0.1], [-35.0, 35.0], 0.02, 5.0, 10.0)],
            vec![capsule("butt", [-0.02, -0.07, 0.0], [-0.02, 0.07, 0.0], 0.09)],
        ),
        body(
            "right_thigh",
            3,
            [0.0, -0.1, -0.04],
            QUAT_IDENTITY,
            vec![
                hinge("right_hip_x", [1.0, 0.0, 0.0], o, [-25.0, 5.0], 0.01, 5.0, 10.0),
                hinge("right_hip_z", [0.0, 0.0, 1.0], o, [-60.0, 35.0], 0.01, 5.0, 10.0),
                hinge("right_hip_y", [0.0, 1.0, 0.0], o, [-110.0, 20.0], 0.008, 5.0, 20.0),
            ],
            vec![capsule("right_thigh1", o, [0.0, 0.01, -0.34], 0.06)],
        ),
        body(
            "right_shin",
            4,
            [0.0, 0.01, -0.403],
            QUAT_IDENTITY,
            vec![hinge("right_knee", [0.0, -1.0, 0.0], [0.0, 0.0, 0.02], [-160.0, -2.0], 0.006, 1.0, 0.0)],
            vec![capsule("right_shin1", o, [0.0, 0.0, -0.3], 0.049)],
        ),
        body(
            "right_foot",
            5,
            [0.0, 0.0, -0.45],
            QUAT_IDENTITY,
            vec![],
            vec![sphere("right_foot", [0.0, 0.0, 0.1], 0.075)],
        ),
        body(
            "left_thigh",
            3,
            [0.0, 0.1, -0.04],
            QUAT_IDENTITY,
            vec![
                hinge("left_hip_x", [-1.0, 0.0, 0.0], o, [-25.0, 5.0], 0.01, 5.0, 10.0),
                hinge("left_hip_z", [0.0, 0.0, -1.0], o, [-60.0, 35.0], 0.01, 5.0, 10.0),
                hinge("left_hip_y", [0.0, 1.0, 0.0], o, [-110.0, 20.0], 0.01, 5.0, 20.0),
            ],
            vec![capsule("left_thigh1", o, [0.0, -0.01, -0.34], 0.06)],
        ),
        body(
            "left_shin",
            7,
            [0.0, -0.01, -0.403],
            QUAT_IDENTITY,
            vec![hinge("left_knee", [0.0, -1.0, 0.0], [0.0, 0.0, 0.02], [-160.0, -2.0], 0.006, 1.0, 1.0)],
            vec![capsule("left_shin1", o, [0.0, 0.0, -0.3], 0.049)],
        ),
        body(
            "left_foot",
            8,
            [0.0, 0.0, -0.45],
            QUAT_IDENTITY,
            vec![],
            vec![sphere("left_foot", [0.0, 0.0, 0.1], 0.075)],
        ),
        body(
            "right_upper_arm",
            1,
            [0.0, -0.17, 0.06],
            QUAT_IDENTITY,
            vec![
                hinge("right_shoulder1", [2.0, 1.0, 1.0], o, [-85.0, 60.0], 0.0068, 1.0, 1.0),
                hinge("right_shoulder2", [0.0, -1.0, 1.0], o, [-85.0, 60.0], 0.0051, 1.0, 1.0),
            ],
            vec![capsule("right_uarm1", o, [0.16, -0.16, -0.16], 0.04)],
        ),
        body(
            "right_lower_arm",
            10,
            [0.18, -0.18, -0.18],
            QUAT_IDENTITY,
            vec![hinge("right_elbow", [0.0, -1.0, 1.0], o, [-90.0, 50.0], 0.0028, 1.0, 0.0)],
            vec![
                capsule("right_larm", [0.01, 0.01, 0.01], [0.17, 0.17, 0.17], 0.031),
                sphere("right_hand", [0.18, 0.18, 0.18], 0.04),
            ],
        ),
        body(
            "left_upper_arm",
            1,
            [0.0, 0.17, 0.06],
            QUAT_IDENTITY,
            vec![
                hinge("left_shoulder1", [2.0, -1.0, 1.0], o, [-60.0, 85.0], 0.0068, 1.0, 1.0),
                hinge("left_shoulder2", [0.0, 1.0, 1.0], o, [-60.0, 85.0], 0.0051, 1.0, 1.0),
            ],
            vec![capsule("left_uarm1", o, [0.16, 0.16, -0.16], 0.04)],
        ),
        body(
            "left_lower_arm",
            12,
            [0.18, 0.18, -0.18],
            QUAT_IDENTITY,
            vec![hinge("left_elbow", [0.0, -1.0, -1.0], o, [-90.0, 50.0], 0.0028, 1.0, 0.0)],
            vec![
                capsule("left_larm", [0.01, -0.01, 0.01], [0.17, -0.17, 0.17], 0.031),
                sphere("left_hand", [0.18, -0.18, 0.18], 0.04),
            ],
        ),
    ];
    let gears: [(&'static str, f64); 17] = [
        ("abdomen_y", 100.0),
        ("abdomen_z", 100.0),
        ("abdomen_x", 100.0),
        ("right_hip_x", 100.0),
        ("right_hip_z", 100.0),
        ("right_hip_y", 300.0),
        ("right_knee", 200.0),
        ("left_hip_x", 100.0),
        ("left_hip_z", 100.0),
        ("left_hip_y", 300.0),
        ("left_knee", 200.0),
        ("right_shoulder1", 25.0),
        ("right_shoulder2", 25.0),
        ("right_elbow", 25.0),
        ("left_shoulder1", 25.0),
        ("left_shoulder2", 25.0),
        ("left_elbow", 25.0),
    ];
    ModelDesc {
        name: "humanoid",
        timestep: 0.003,
        frame_skip: 5,
        gravity: [0.0, 0.0, -9.81],
        floor: Floor {
            name: "floor",
            contact: Contact { friction: [1.0, 0.1, 0.1], contype: 1, conaffinity: 1, condim: 3 },
        },
        bodies,
        motors: gears
            .iter()
            .map(|&(joint, gear)| MotorDesc { joint, gear, ctrlrange: [-0.4, 0.4] })
            .collect(),
        total_mass: None,
        mujoco: MjOptions {
            geom_margin: 0.001,
            pgs_iterations: Some(50),
            ..MjOptions::defaults(Integrator::Rk4)
        },
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance
mod tests {
    use super::*;
    use crate::model::inertia::compile_inertials;

    #[test]
    fn sizes_addresses_and_welds_match_the_reference_model() {
        // docs/families.md §1.4: 14 bodies with the world, nq 24, nv 23, 17 motors; 18 geoms
        // with the floor.
        let m = humanoid();
        assert_eq!((m.nbody(), m.ngeom(), m.nq(), m.nv(), m.motors.len()), (14, 18, 24, 23, 17));
        assert!((m.dt() - 0.015).abs() < 1e-15);
        let mut qpos0 = vec![0.0, 0.0, 1.4, 1.0, 0.0, 0.0, 0.0];
        qpos0.extend([0.0; 17]);
        assert_eq!(m.qpos0(), qpos0);
        // Actuator order abdomen_y, abdomen_z, abdomen_x, …: the first two are swapped against
        // the joint (DOF) order abdomen_z, abdomen_y.
        let mut dofs = vec![7, 6];
        dofs.extend(8..23);
        assert_eq!(m.motor_dofs(), dofs);
        assert_eq!((m.qpos_of("abdomen_z"), m.dof_of("left_elbow")), (Some(7), Some(22)));
        // The feet are jointless, welded to the shins.
        let welds: Vec<usize> = (0..m.nbody()).map(|b| m.weld_root(b)).collect();
        assert_eq!(welds, vec![0, 1, 2, 3, 4, 5, 5, 7, 8, 8, 10, 11, 12, 13]);
    }

    #[test]
    fn masses_follow_the_geom_formulas() {
        let m = humanoid();
        let ins = compile_inertials(&m);
        let pi = std::f64::consts::PI;
        let sphere = |r: f64| 1000.0 * 4.0 * pi * r * r * r / 3.0;
        let capsule = |r: f64, len: f64| sphere(r) + 1000.0 * pi * r * r * len;
        // A foot is one sphere of radius 0.075; the torso a 0.14 m capsule of radius 0.07, the
        // head (r 0.09) and a 0.12 m capsule of radius 0.06.
        assert!((ins[6].mass - sphere(0.075)).abs() < 1e-12);
        let torso = capsule(0.07, 0.14) + sphere(0.09) + capsule(0.06, 0.12);
        assert!((ins[1].mass - torso).abs() < 1e-12, "{}", ins[1].mass);
        let total: f64 = ins.iter().map(|i| i.mass).sum();
        // 42.116 kg in all (the cross-check compares every body with MuJoCo's compiler).
        assert!((total - 42.116_030_492_129_88).abs() < 1e-9, "total {total}");
    }

    #[test]
    fn self_collisions_follow_contype_conaffinity() {
        let m = humanoid();
        let g = |name: &str| 1 + m.geoms().position(|(_, g)| g.name == name).unwrap();
        // Non-adjacent bodies collide (frictionless), parent–child and welded pairs do not.
        assert!(m.geoms_collide(g("right_hand"), g("right_thigh1")));
        assert!(
            m.geoms_collide(g("right_foot"), g("left_foot"))
                && m.pair_is_frictionless(g("right_foot"), g("left_foot"))
        );
        assert!(m.geoms_collide(g("torso1"), g("butt")));
        assert!(!m.geoms_collide(g("torso1"), g("lwaist")) && !m.geoms_collide(g("butt"), g("right_thigh1")));
        assert!(
            !m.geoms_collide(g("right_shin1"), g("right_foot"))
                && !m.geoms_collide(g("right_thigh1"), g("right_foot"))
        );
        assert!(!m.geoms_collide(g("head"), g("uwaist")));
        assert!(m.geoms_collide(0, g("right_foot")) && !m.pair_is_frictionless(0, g("right_foot")));
    }
}
