//! A [`ModelDesc`] written out as MJCF, so MuJoCo runs the very same description (issue 5, "The
//! MuJoCo backend").
//!
//! Local coordinates and radians; geoms carry their density and MuJoCo derives inertia from them
//! (`inertiafromgeom`). `settotalmass` (deprecated in MuJoCo 4) is expressed by scaling every
//! density by the same factor, which is what it does. Per-task parameters are not written here:
//! the MuJoCo backend assigns them to the compiled model's arrays, as rand_param_envs does.

use std::fmt::Write;

use super::desc::{Integrator, JointKind, ModelDesc, Quat, Shape, Vec3};
use super::inertia::body_inertial;

fn v(x: Vec3) -> String {
    format!("{} {} {}", x[0], x[1], x[2])
}

fn q(x: Quat) -> String {
    format!("{} {} {} {}", x[0], x[1], x[2], x[3])
}

/// The density factor that makes the total mass `model.total_mass` (1 without one).
fn density_scale(model: &ModelDesc) -> f64 {
    model
        .total_mass
        .map_or(1.0, |total| total / model.bodies.iter().map(|b| body_inertial(&b.geoms).mass).sum::<f64>())
}

/// The MJCF document of `model`.
pub fn to_mjcf(model: &ModelDesc) -> String {
    let o = &model.mujoco;
    let integrator = match o.integrator {
        Integrator::Euler => "Euler",
        Integrator::Rk4 => "RK4",
    };
    let mut x = String::new();
    let _ = writeln!(x, "<mujoco model=\"{}\">", model.name);
    let _ = writeln!(x, "  <compiler angle=\"radian\" inertiafromgeom=\"true\"/>");
    let solver = o.pgs_iterations.map_or(String::new(), |n| format!(" solver=\"PGS\" iterations=\"{n}\""));
    let _ = writeln!(
        x,
        "  <option timestep=\"{}\" gravity=\"{}\" integrator=\"{integrator}\"{solver}/>",
        model.timestep,
        v(model.gravity)
    );
    let _ = writeln!(
        x,
        "  <default>\n    <joint solimplimit=\"{}\" solreflimit=\"{} {}\"/>\n    \
         <geom solimp=\"{}\" solref=\"{} {}\" margin=\"{}\"/>\n  </default>",
        v(o.limit_solimp),
        o.limit_solref[0],
        o.limit_solref[1],
        v(o.geom_solimp),
        o.geom_solref[0],
        o.geom_solref[1],
        o.geom_margin
    );
    let f = &model.floor.contact;
    let _ = writeln!(
        x,
        "  <worldbody>\n    <geom name=\"{}\" type=\"plane\" size=\"40 40 40\" friction=\"{}\" \
         contype=\"{}\" conaffinity=\"{}\" condim=\"{}\"/>",
        model.floor.name,
        v(f.friction),
        f.contype,
        f.conaffinity,
        f.condim
    );
    write_children(model, 0, 2, density_scale(model), &mut x);
    let _ = writeln!(x, "  </worldbody>\n  <actuator>");
    for m in &model.motors {
        let _ = writeln!(
            x,
            "    <motor joint=\"{}\" gear=\"{}\" ctrllimited=\"true\" ctrlrange=\"{} {}\"/>",
            m.joint, m.gear, m.ctrlrange[0], m.ctrlrange[1]
        );
    }
    let _ = writeln!(x, "  </actuator>\n</mujoco>");
    x
}

fn write_children(model: &ModelDesc, parent: usize, depth: usize, density_scale: f64, x: &mut String) {
    let pad = "  ".repeat(depth);
    for (k, b) in model.bodies.iter().enumerate().filter(|(_, b)| b.parent == parent) {
        let _ = writeln!(x, "{pad}<body name=\"{}\" pos=\"{}\" quat=\"{}\">", b.name, v(b.pos), q(b.quat));
        for j in &b.joints {
            let kind = match j.kind {
                JointKind::Slide => "slide",
                JointKind::Hinge => "hinge",
                JointKind::Free => {
                    // A free joint has no axis, range, spring or ref; qpos0 is the body's pose.
                    let _ = writeln!(
                        x,
                        "{pad}  <joint name=\"{}\" type=\"free\" damping=\"{}\" armature=\"{}\"/>",
                        j.name, j.damping, j.armature
                    );
                    continue;
                }
            };
            let range = j.range.map_or(" limited=\"false\"".to_owned(), |[lo, hi]| {
                format!(" limited=\"true\" range=\"{lo} {hi}\"")
            });
            let _ = writeln!(
                x,
                "{pad}  <joint name=\"{}\" type=\"{kind}\" axis=\"{}\" pos=\"{}\"{range} damping=\"{}\" \
                 stiffness=\"{}\" springref=\"{}\" armature=\"{}\" ref=\"{}\"/>",
                j.name,
                v(j.axis),
                v(j.pos),
                j.damping,
                j.stiffness,
                j.springref,
                j.armature,
                j.reference
            );
        }
        for g in &b.geoms {
            let (kind, size) = match g.shape {
                Shape::Capsule { radius, half_length } => ("capsule", format!("{radius} {half_length}")),
                Shape::Sphere { radius } => ("sphere", format!("{radius}")),
            };
            let c = &g.contact;
            let _ = writeln!(
                x,
                "{pad}  <geom name=\"{}\" type=\"{kind}\" size=\"{size}\" pos=\"{}\" quat=\"{}\" density=\"{}\" \
                 friction=\"{}\" contype=\"{}\" conaffinity=\"{}\" condim=\"{}\"/>",
                g.name,
                v(g.pos),
                q(g.quat),
                g.density * density_scale,
                v(c.friction),
                c.contype,
                c.conaffinity,
                c.condim
            );
        }
        write_children(model, k + 1, depth + 1, density_scale, x);
        let _ = writeln!(x, "{pad}</body>");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::robots;

    #[test]
    fn mjcf_nests_bodies_and_lists_every_element() {
        for m in
            [robots::half_cheetah(), robots::hopper(), robots::walker2d(), robots::ant(), robots::humanoid()]
        {
            let x = to_mjcf(&m);
            assert_eq!(x.matches("<body ").count(), m.bodies.len());
            assert_eq!(x.matches("</body>").count(), m.bodies.len());
            assert_eq!(x.matches("<joint name").count(), m.joints().count());
            assert_eq!(x.matches("<geom name").count(), m.ngeom());
            assert_eq!(x.matches("<motor ").count(), m.motors.len());
        }
        let x = to_mjcf(&robots::walker2d());
        // foot_left is nested in leg_left, which is nested in thigh_left.
        let (t, l, f) = (
            x.find("\"thigh_left\"").unwrap(),
            x.find("\"leg_left\"").unwrap(),
            x.find("\"foot_left\"").unwrap(),
        );
        assert!(t < l && l < f);
        assert!(x.contains("integrator=\"RK4\"") && x.contains("timestep=\"0.004\""));
        let x = to_mjcf(&robots::ant());
        assert!(x.contains("<joint name=\"root\" type=\"free\" damping=\"0\" armature=\"0\"/>"));
        assert!(x.contains("margin=\"0.01\"") && !x.contains("solver="));
        let x = to_mjcf(&robots::humanoid());
        assert!(x.contains("integrator=\"RK4\" solver=\"PGS\" iterations=\"50\""));
        assert_eq!(x.matches("<joint name=\"right_hip_").count(), 3);
    }

    #[test]
    fn total_mass_becomes_a_density_scale() {
        let m = robots::half_cheetah();
        let s = density_scale(&m);
        let raw: f64 = m.bodies.iter().map(|b| body_inertial(&b.geoms).mass).sum();
        assert!((raw * s - 14.0).abs() < 1e-12);
        assert_eq!(density_scale(&robots::hopper()), 1.0);
    }
}
