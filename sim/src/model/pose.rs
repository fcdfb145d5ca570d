//! Rigid transforms in `f64` with plain arithmetic (docs/physics.md §2.2): the free root's
//! state conversions between rapier's frame and MuJoCo's free-joint layout, and the poses of
//! welded bodies, computed without FMA-sensitive calls so they are the same bits on every CPU
//! (docs/determinism.md).

use super::desc::{Quat, Vec3};

/// A rigid transform in `f64`: position and unit quaternion `(w, x, y, z)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pose64 {
    /// Position.
    pub pos: Vec3,
    /// Orientation.
    pub quat: Quat,
}

impl Pose64 {
    /// No displacement, no rotation.
    pub const IDENTITY: Self = Self { pos: [0.0; 3], quat: [1.0, 0.0, 0.0, 0.0] };

    /// This transform followed by `(pos, quat)` expressed in its frame.
    pub fn then(self, pos: Vec3, quat: Quat) -> Self {
        let r = rotate(self.quat, pos);
        Self {
            pos: [self.pos[0] + r[0], self.pos[1] + r[1], self.pos[2] + r[2]],
            quat: quat_mul(self.quat, quat),
        }
    }
}

/// The Hamilton product `a · b`.
pub(crate) fn quat_mul(a: Quat, b: Quat) -> Quat {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// `a × b`.
pub(crate) fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// `v` rotated by the unit quaternion `q`: `v + 2w (u × v) + 2 u × (u × v)` with `u = q.xyz`.
pub(crate) fn rotate(q: Quat, v: Vec3) -> Vec3 {
    let u = [q[1], q[2], q[3]];
    let t = cross(u, v);
    let t = [2.0 * t[0], 2.0 * t[1], 2.0 * t[2]];
    let c = cross(u, t);
    [v[0] + q[0] * t[0] + c[0], v[1] + q[0] * t[1] + c[1], v[2] + q[0] * t[2] + c[2]]
}

/// The conjugate (the inverse of a unit quaternion).
pub(crate) fn conj(q: Quat) -> Quat {
    [q[0], -q[1], -q[2], -q[3]]
}

/// `a + b`.
pub(crate) fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_and_composition_match_hand_values() {
        // A quarter turn about z takes x to y; composing two gives a half turn.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let q = [h, 0.0, 0.0, h];
        let r = rotate(q, [1.0, 0.0, 0.0]);
        assert!((r[0]).abs() < 1e-15 && (r[1] - 1.0).abs() < 1e-15 && r[2] == 0.0);
        let half = quat_mul(q, q);
        assert!((half[0]).abs() < 1e-15 && (half[3] - 1.0).abs() < 1e-15);
        assert_eq!(quat_mul(q, conj(q)).map(|x| (x * 1e12).round() / 1e12), [1.0, 0.0, 0.0, 0.0]);
        let p = Pose64::IDENTITY.then([1.0, 0.0, 0.0], q).then([1.0, 0.0, 0.0], q);
        assert!((p.pos[0] - 1.0).abs() < 1e-15 && (p.pos[1] - 1.0).abs() < 1e-15);
        assert_eq!(add([1.0, 2.0, 3.0], [0.5, 0.5, 0.5]), [1.5, 2.5, 3.5]);
    }
}
