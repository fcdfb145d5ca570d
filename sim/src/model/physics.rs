//! The engine-independent view of a simulated robot: MuJoCo-layout state in, one env step, state
//! out (issue 5: "observations and rewards are written once against qpos/qvel/body positions").

use super::desc::{ModelDesc, Vec3};

/// A spatial force `(τx, τy, τz, fx, fy, fz)`, torque first as in MuJoCo's `cfrc_ext`.
pub type Wrench = [f64; 6];

/// A physics backend running one [`ModelDesc`] with one [`super::PhysParams`].
///
/// `qpos`/`qvel` are in MuJoCo's order and sign conventions (joint order of the description;
/// slides in metres from the model pose plus `ref`, hinges in radians; a free joint as MuJoCo
/// lays it out, [`super::desc::JointKind::Free`]).
pub trait Physics: Send {
    /// The description being simulated.
    fn model(&self) -> &ModelDesc;
    /// Sets the generalized state; limited joints are clamped into their range first
    /// (docs/physics.md §2.3: the engines would otherwise start from different postures).
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]);
    /// Holds `ctrl` (one entry per motor, clipped to its control range) for one env step of
    /// `frame_skip · timestep` seconds.
    fn step(&mut self, ctrl: &[f64]);
    /// Generalized positions (length nq). Right after [`Physics::set_state`] a free joint's
    /// quaternion is the one given, unnormalised, as MuJoCo keeps it until the next step.
    fn qpos(&self) -> &[f64];
    /// Generalized velocities (length nv).
    fn qvel(&self) -> &[f64];
    /// World position of body `body`'s frame origin (MuJoCo `xpos`; id 0 is the world).
    fn xpos(&self, body: usize) -> Vec3;
    /// The control held during the last [`Physics::step`], as given (MuJoCo `ctrl`, which the
    /// actuators clip); zeros after [`Physics::set_state`]. The default is empty (unknown).
    fn ctrl(&self) -> &[f64] {
        &[]
    }
    /// Every body's external contact wrench over the last physics step (the last of an env
    /// step's `frame_skip`), by body id: `(τ, f)` in world axes with the torque about the world
    /// origin, the world's own row zeros; all zeros after [`Physics::set_state`]
    /// (docs/physics.md §2.5). [`super::kinematics::com_based`] moves it to MuJoCo's `cfrc_ext`
    /// convention.
    fn contact_wrenches(&self) -> Vec<Wrench>;
    /// A boxed copy with the same state.
    fn clone_box(&self) -> Box<dyn Physics>;
}

impl Clone for Box<dyn Physics> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// `qpos` with every limited joint clamped into its range (free joints have none).
pub fn clamp_to_limits(model: &ModelDesc, qpos: &[f64]) -> Vec<f64> {
    let mut out = qpos.to_vec();
    for a in model.joint_addresses() {
        if let Some([lo, hi]) = a.joint.range {
            out[a.qpos] = out[a.qpos].clamp(lo, hi);
        }
    }
    out
}
