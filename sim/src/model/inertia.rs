//! Body mass and inertia derived from geoms, as MuJoCo's compiler does with `inertiafromgeom`
//! (docs/physics.md §1.4, §2.2 "Mass, inertia, damping, friction per task").
//!
//! Per geom: capsule and sphere mass and principal inertia from the density. Per body: a single
//! geom's frame is the inertial frame; several geoms are combined into one tensor about the joint
//! COM and diagonalised, principal moments in decreasing order. `settotalmass` scales every mass
//! and inertia by one factor. The results equal MuJoCo 4.0.1's compiled `body_mass`,
//! `body_inertia`, `body_ipos`, `body_iquat` (tests below carry its numbers).

use std::f64::consts::PI;

use rapier3d::na::{Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};

use super::desc::{GeomDesc, ModelDesc, Quat, Shape, Vec3};

/// A body's inertial frame: mass, centre of mass and principal inertia with its orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (MuJoCo `body_ipos`).
    pub ipos: Vec3,
    /// Principal axes in the body frame (MuJoCo `body_iquat`).
    pub iquat: Quat,
    /// Principal moments about `ipos` along the `iquat` axes (MuJoCo `body_inertia`).
    pub inertia: Vec3,
}

impl Inertial {
    /// The world body's: nothing.
    pub const ZERO: Self = Self { mass: 0.0, ipos: [0.0; 3], iquat: [1.0, 0.0, 0.0, 0.0], inertia: [0.0; 3] };
}

/// Mass and principal inertia of one geom in its own frame (MuJoCo `mjCGeom::SetInertia`).
pub fn geom_mass_inertia(g: &GeomDesc) -> (f64, Vec3) {
    match g.shape {
        Shape::Sphere { radius: r } => {
            let m = g.density * 4.0 * PI * r * r * r / 3.0;
            let i = 2.0 * m * r * r / 5.0;
            (m, [i, i, i])
        }
        Shape::Capsule { radius: r, half_length } => {
            let h = 2.0 * half_length;
            let ms = g.density * 4.0 * PI * r * r * r / 3.0;
            let mc = g.density * PI * r * r * h;
            let axial = mc * r * r / 2.0 + 2.0 * ms * r * r / 5.0;
            let perp = mc * (3.0 * r * r + h * h) / 12.0
                + ms * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0);
            (mc + ms, [perp, perp, axial])
        }
    }
}

fn rot(q: Quat) -> Matrix3<f64> {
    let uq = UnitQuaternion::from_quaternion(rapier3d::na::Quaternion::new(q[0], q[1], q[2], q[3]));
    *uq.to_rotation_matrix().matrix()
}

fn quat_of(m: Matrix3<f64>) -> Quat {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    let q = if q.w < 0.0 { -q.into_inner() } else { q.into_inner() };
    [q.w, q.i, q.j, q.k]
}

/// The inertial frame of a body with these geoms (before any `settotalmass` scaling).
pub fn body_inertial(geoms: &[GeomDesc]) -> Inertial {
    match geoms {
        [] => Inertial::ZERO,
        [g] => {
            let (mass, inertia) = geom_mass_inertia(g);
            Inertial { mass, ipos: g.pos, iquat: g.quat, inertia }
        }
        _ => combine(
            geoms
                .iter()
                .map(|g| {
                    let (m, i) = geom_mass_inertia(g);
                    let r = rot(g.quat);
                    (m, g.pos, r * Matrix3::from_diagonal(&Vector3::from(i)) * r.transpose())
                })
                .collect(),
        ),
    }
}

/// Masses at centres `p` with inertia tensors about them, in one frame, combined into one
/// inertial frame: the tensor about the common centre of mass, diagonalised, principal moments in
/// decreasing order (MuJoCo's compiler).
fn combine(parts: Vec<(f64, Vec3, Matrix3<f64>)>) -> Inertial {
    let mass: f64 = parts.iter().map(|p| p.0).sum();
    let com = parts.iter().fold(Vector3::zeros(), |acc, p| acc + Vector3::from(p.1) * p.0) / mass;
    let tensor = parts.iter().fold(Matrix3::zeros(), |acc, (m, p, i)| {
        let d = Vector3::from(*p) - com;
        acc + i + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * *m
    });
    let eig = SymmetricEigen::new(tensor);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let mut axes = Matrix3::from_columns(&order.map(|k| eig.eigenvectors.column(k).into_owned()));
    if axes.determinant() < 0.0 {
        axes.set_column(2, &(-axes.column(2)));
    }
    Inertial { mass, ipos: com.into(), iquat: quat_of(axes), inertia: order.map(|k| eig.eigenvalues[k]) }
}

/// The inertial frame of several bodies rigidly welded together: each body's inertial frame with
/// the pose `(pos, quat)` of that body in a common frame, combined in that frame. This is what a
/// jointless body adds to the body it is welded to (docs/physics.md §2.3).
pub fn weld_inertials(parts: &[(Inertial, Vec3, Quat)]) -> Inertial {
    if let [(one, pos, quat)] = parts
        && *pos == [0.0; 3]
        && *quat == [1.0, 0.0, 0.0, 0.0]
    {
        return *one;
    }
    combine(
        parts
            .iter()
            .filter(|(i, _, _)| i.mass > 0.0)
            .map(|(i, pos, quat)| {
                let r = rot(*quat);
                let com = Vector3::from(*pos) + r * Vector3::from(i.ipos);
                let t = inertia_tensor(i);
                let t = Matrix3::new(
                    t[0][0], t[0][1], t[0][2], t[1][0], t[1][1], t[1][2], t[2][0], t[2][1], t[2][2],
                );
                (i.mass, com.into(), r * t * r.transpose())
            })
            .collect(),
    )
}

/// Every body's inertial frame, indexed by MuJoCo body id (0 = world), with `settotalmass`
/// applied.
pub fn compile_inertials(model: &ModelDesc) -> Vec<Inertial> {
    let mut out: Vec<Inertial> =
        std::iter::once(Inertial::ZERO).chain(model.bodies.iter().map(|b| body_inertial(&b.geoms))).collect();
    if let Some(total) = model.total_mass {
        let scale = total / out.iter().map(|i| i.mass).sum::<f64>();
        for i in &mut out {
            i.mass *= scale;
            i.inertia = i.inertia.map(|x| x * scale);
        }
    }
    out
}

/// The inertia tensor `R diag(I) Rᵀ` of an inertial frame, in the body frame (row-major).
pub fn inertia_tensor(i: &Inertial) -> [[f64; 3]; 3] {
    let r = rot(i.iquat);
    let t = r * Matrix3::from_diagonal(&Vector3::from(i.inertia)) * r.transpose();
    [[t[(0, 0)], t[(0, 1)], t[(0, 2)]], [t[(1, 0)], t[(1, 1)], t[(1, 2)]], [t[(2, 0)], t[(2, 1)], t[(2, 2)]]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::robots;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-12)
    }

    // MuJoCo 4.0.1, `mujoco.MjModel.from_xml_path(...)` of the reference cheetah
    // (half_cheetah-old-gym.xml) and of hopper-rand-params.xml rewritten in local coordinates:
    // `print(m.body_mass[b], m.body_inertia[b], m.body_ipos[b], m.body_iquat[b])`.
    #[test]
    fn cheetah_matches_mujoco_compiled_inertia() {
        let ins = compile_inertials(&robots::half_cheetah());
        let expect_mass = [0.0, 6.25020920502092, 1.5435146443514645, 1.5874476987447697, 1.0953974895397491];
        for (b, m) in expect_mass.iter().enumerate() {
            assert!(close(ins[b].mass, *m, 1e-12), "body {b}: {} vs {m}", ins[b].mass);
        }
        let torso = ins[1];
        for (x, e) in torso.inertia.iter().zip([0.8971176881117434, 0.8856554522351578, 0.01796092340796636])
        {
            assert!(close(*x, e, 1e-10), "{x} vs {e}");
        }
        for (x, e) in torso.ipos.iter().zip([0.15238987816307403, 0.0, 0.02539831302717901]) {
            assert!((x - e).abs() < 1e-12);
        }
        // The principal frame equals MuJoCo's up to axis signs: compare tensors.
        let mj = Inertial {
            iquat: [0.5224297915933479, 0.4765155956059912, 0.4765155956059912, 0.5224297915933479],
            ..torso
        };
        let (a, b) = (inertia_tensor(&torso), inertia_tensor(&mj));
        for r in 0..3 {
            for c in 0..3 {
                assert!((a[r][c] - b[r][c]).abs() < 1e-10, "{a:?} vs {b:?}");
            }
        }
        let total: f64 = ins.iter().map(|i| i.mass).sum();
        assert!(close(total, 14.0, 1e-12));
    }

    #[test]
    fn hopper_matches_mujoco_compiled_inertia() {
        let ins = compile_inertials(&robots::hopper());
        let expect = [
            (3.665191429188093, [0.06924593807287505, 0.06924593807287505, 0.00445058959258554]),
            (4.057890510886818, [0.09329875682692193, 0.09329875682692193, 0.00494146344470895]),
            (2.7813566959781637, [0.07230254017320971, 0.07230254017320971, 0.00218219214508552]),
            (5.315574769873931, [0.1035230805900054, 0.1035230805900054, 0.00924231425944889]),
        ];
        for (b, (m, i)) in expect.iter().enumerate() {
            let got = ins[b + 1];
            assert!(close(got.mass, *m, 1e-12));
            for (g, e) in got.inertia.iter().zip(i) {
                assert!(close(*g, *e, 1e-12));
            }
        }
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let q = ins[4].iquat;
        assert!((q[0] - h).abs() < 1e-15 && (q[2] + h).abs() < 1e-15, "foot iquat {q:?}");
        assert_eq!(ins[2].ipos, [0.0, 0.0, -0.225]);
    }

    #[test]
    fn ant_matches_hand_computed_and_mujoco_compiled_inertia() {
        // By hand from the XML: density 5. Torso sphere r = 0.25: m = 5·(4/3)π·0.25³,
        // I = (2/5)·m·r². Capsules r = 0.08 from (0, 0, 0) to (±0.2, ±0.2, 0) (h = 0.2√2) or to
        // (±0.4, ±0.4, 0) (h = 0.4√2): a cylinder m_c = 5πr²h plus two hemispheres m_s = 5·(4/3)πr³,
        // axial m_c·r²/2 + (2/5)·m_s·r², perpendicular m_c(3r² + h²)/12 + m_s(2r²/5 + h²/4 + 3hr/8).
        let ins = compile_inertials(&robots::ant());
        let sphere_m = 5.0 * 4.0 / 3.0 * PI * (0.25 * 0.25 * 0.25);
        let capsule = |h: f64| {
            let r = 0.08f64;
            let (mc, ms) = (5.0 * PI * r * r * h, 5.0 * 4.0 / 3.0 * PI * r * r * r);
            let perp = mc * (3.0 * r * r + h * h) / 12.0
                + ms * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0);
            (mc + ms, perp, mc * r * r / 2.0 + 2.0 * ms * r * r / 5.0)
        };
        assert!(close(ins[1].mass, sphere_m, 1e-14));
        assert!(ins[1].inertia.iter().all(|&i| close(i, 0.4 * sphere_m * 0.0625, 1e-14)));
        let (short, long) = (capsule(0.2 * 2f64.sqrt()), capsule(0.4 * 2f64.sqrt()));
        for leg in 0..4 {
            for (b, (m, perp, axial)) in [(2 + 3 * leg, short), (3 + 3 * leg, short), (4 + 3 * leg, long)] {
                assert!(close(ins[b].mass, m, 1e-13), "body {b}");
                let i = ins[b].inertia;
                assert!(close(i[0], perp, 1e-13) && close(i[1], perp, 1e-13) && close(i[2], axial, 1e-13));
            }
        }
        // MuJoCo 4.0.1's compiled values of the reference ant.xml (torso, front_left_leg, its foot),
        // and its frames: the capsule's midpoint, z along the capsule.
        let mujoco = [
            (1, 0.32724923474893675, [0.008181230868723419; 3]),
            (2, 0.03915775372846671, [0.0005679660831928001, 0.0005679660831928001, 0.00011844189805957145]),
            (4, 0.06759220453268026, [0.0026747906600381815, 0.0026747906600381815, 0.00020943214063305483]),
        ];
        for (b, m, i) in mujoco {
            assert!(close(ins[b].mass, m, 1e-12), "body {b}");
            assert!(ins[b].inertia.iter().zip(i).all(|(a, e)| close(*a, e, 1e-12)), "body {b}");
        }
        assert_eq!(ins[4].ipos, [0.2, 0.2, 0.0]);
        let q = ins[2].iquat;
        assert!((q[0] - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15 && (q[1] - 0.5).abs() < 1e-15);
        assert!((q[2] + 0.5).abs() < 1e-15 && q[3].abs() < 1e-15);
    }

    #[test]
    fn welding_combines_about_the_common_centre_of_mass() {
        // The torso and its four welded `*_leg` capsules: 0.4839 kg centred on the torso, with the
        // capsules' tensors rotated and shifted (parallel axes) into the torso frame.
        let ant = robots::ant();
        let ins = compile_inertials(&ant);
        let parts: Vec<_> =
            [1, 2, 5, 8, 11].iter().map(|&b| (ins[b], [0.0; 3], [1.0, 0.0, 0.0, 0.0])).collect();
        let w = weld_inertials(&parts);
        assert!(close(w.mass, ins[1].mass + 4.0 * ins[2].mass, 1e-14));
        assert!(w.ipos.iter().all(|x| x.abs() < 1e-15), "{:?}", w.ipos);
        // About z each capsule adds its perpendicular moment plus m·d² with d = |(0.1, 0.1)|.
        let (m, i) = (ins[2].mass, ins[2].inertia);
        let izz = ins[1].inertia[2] + 4.0 * (i[0] + m * 0.02);
        let t = inertia_tensor(&w);
        assert!(close(t[2][2], izz, 1e-12), "{} vs {izz}", t[2][2]);
        // About x: half perpendicular, half axial (the capsules lie along the diagonals), plus m·0.01.
        let ixx = ins[1].inertia[0] + 4.0 * ((i[0] + i[2]) / 2.0 + m * 0.01);
        assert!(close(t[0][0], ixx, 1e-12) && close(t[1][1], ixx, 1e-12) && t[0][1].abs() < 1e-15);
        // A single body at the identity is itself.
        assert_eq!(weld_inertials(&parts[..1]), ins[1]);
    }
}
