//! The MuJoCo backend (cargo feature `mujoco`): the description's MJCF compiled and stepped by
//! PyPI `mujoco` inside an embedded Python (docs/physics.md §3).
//!
//! The venv is found from `OMRL_MUJOCO_VENV`, else `VIRTUAL_ENV`, else `.venv-mujoco` at the
//! repository root (what `scripts/setup-mujoco.sh` creates); its site-packages are added to the
//! embedded interpreter's path. Per-task parameters are assigned to the compiled model's
//! `body_mass`, `body_inertia`, `dof_damping` and `geom_friction` arrays, as rand_param_envs does.

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use pyo3::prelude::*;
use pyo3::types::PySlice;

use super::desc::{ModelDesc, Vec3};
use super::mjcf::to_mjcf;
use super::params::PhysParams;
use super::physics::{Physics, Wrench, clamp_to_limits};
use super::pose::cross;

fn venv_dir() -> PathBuf {
    std::env::var_os("OMRL_MUJOCO_VENV")
        .or_else(|| std::env::var_os("VIRTUAL_ENV"))
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.venv-mujoco")))
}

fn site_packages(venv: &std::path::Path) -> Result<PathBuf, String> {
    let lib = venv.join("lib");
    let entries = std::fs::read_dir(&lib).map_err(|e| format!("no venv at {} ({e})", venv.display()))?;
    entries
        .filter_map(Result::ok)
        .map(|e| e.path().join("site-packages"))
        .find(|p| p.is_dir())
        .ok_or_else(|| format!("no site-packages under {}", lib.display()))
}

/// The `mujoco` package version, or why it cannot be imported (run `scripts/setup-mujoco.sh`).
/// Adds the venv to the interpreter's path on first call.
pub fn mujoco_version() -> Result<String, String> {
    static VERSION: OnceLock<Result<String, String>> = OnceLock::new();
    VERSION
        .get_or_init(|| {
            let sp = site_packages(&venv_dir())?;
            Python::attach(|py| -> PyResult<String> {
                py.import("site")?.call_method1("addsitedir", (sp.to_string_lossy().into_owned(),))?;
                py.import("mujoco")?.getattr("__version__")?.extract()
            })
            .map_err(|e| format!("cannot import mujoco from {}: {e}", sp.display()))
        })
        .clone()
}

/// A [`ModelDesc`] compiled by MuJoCo, with MuJoCo-layout state cached on the Rust side.
pub struct MujocoSim {
    model: Arc<ModelDesc>,
    mj: Py<PyAny>,
    m: Py<PyAny>,
    d: Py<PyAny>,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    xpos: Vec<Vec3>,
    ctrl: Vec<f64>,
    stepped: bool,
}

/// `obj.attr[:] = value` (numpy array assignment from a list).
fn assign<'py, T: IntoPyObject<'py>>(obj: &Bound<'py, PyAny>, attr: &str, value: T) -> PyResult<()> {
    obj.getattr(attr)?.set_item(PySlice::full(obj.py()), value)
}

impl MujocoSim {
    /// Compiles `model` in MuJoCo and assigns `params` to its arrays.
    pub fn new(model: Arc<ModelDesc>, params: &PhysParams) -> Result<Self, String> {
        mujoco_version()?;
        let xml = to_mjcf(&model);
        Python::attach(|py| -> PyResult<Self> {
            let mj = py.import("mujoco")?;
            let m = mj.getattr("MjModel")?.call_method1("from_xml_string", (xml,))?;
            assign(&m, "body_mass", params.body_mass.clone())?;
            assign(&m, "body_inertia", params.body_inertia.iter().map(|i| i.to_vec()).collect::<Vec<_>>())?;
            assign(&m, "dof_damping", params.dof_damping.clone())?;
            assign(&m, "geom_friction", params.geom_friction.iter().map(|f| f.to_vec()).collect::<Vec<_>>())?;
            let d = mj.getattr("MjData")?.call1((&m,))?;
            let mut sim = Self {
                qpos: Vec::new(),
                qvel: Vec::new(),
                xpos: Vec::new(),
                ctrl: vec![0.0; model.motors.len()],
                stepped: false,
                model: model.clone(),
                mj: mj.into_any().unbind(),
                m: m.unbind(),
                d: d.unbind(),
            };
            sim.read(py)?;
            Ok(sim)
        })
        .map_err(|e| format!("MuJoCo could not build {}: {e}", model.name))
    }

    /// MuJoCo's compiled `body_mass` and `body_inertia` of the description's MJCF, before any
    /// task parameters are assigned (for checking [`super::inertia`] against MuJoCo).
    pub fn compiled_inertia(model: &ModelDesc) -> Result<(Vec<f64>, Vec<Vec3>), String> {
        mujoco_version()?;
        Python::attach(|py| -> PyResult<(Vec<f64>, Vec<Vec3>)> {
            let m = py
                .import("mujoco")?
                .getattr("MjModel")?
                .call_method1("from_xml_string", (to_mjcf(model),))?;
            let mass: Vec<f64> = m.getattr("body_mass")?.call_method0("tolist")?.extract()?;
            let inertia: Vec<Vec<f64>> = m.getattr("body_inertia")?.call_method0("tolist")?.extract()?;
            Ok((mass, inertia.iter().map(|i| [i[0], i[1], i[2]]).collect()))
        })
        .map_err(|e| e.to_string())
    }

    /// The `MjData` array `name` (`cinert`, `cvel`, `xipos`, `subtree_com`, `qfrc_actuator`,
    /// `cfrc_ext`, …) flattened in row-major order, as MuJoCo last computed it (for the
    /// cross-checks).
    pub fn data(&self, name: &str) -> Result<Vec<f64>, String> {
        Python::attach(|py| -> PyResult<Vec<f64>> {
            self.d.bind(py).getattr(name)?.call_method0("flatten")?.call_method0("tolist")?.extract()
        })
        .map_err(|e| format!("MjData.{name}: {e}"))
    }

    fn read(&mut self, py: Python<'_>) -> PyResult<()> {
        let d = self.d.bind(py);
        self.qpos = d.getattr("qpos")?.call_method0("tolist")?.extract()?;
        self.qvel = d.getattr("qvel")?.call_method0("tolist")?.extract()?;
        let xpos: Vec<Vec<f64>> = d.getattr("xpos")?.call_method0("tolist")?.extract()?;
        self.xpos = xpos.iter().map(|p| [p[0], p[1], p[2]]).collect();
        Ok(())
    }
}

impl Physics for MujocoSim {
    fn model(&self) -> &ModelDesc {
        &self.model
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) {
        let qpos = clamp_to_limits(&self.model, qpos);
        Python::attach(|py| -> PyResult<()> {
            let (mj, m, d) = (self.mj.bind(py), self.m.bind(py), self.d.bind(py));
            mj.call_method1("mj_resetData", (m, d))?;
            assign(d, "qpos", qpos)?;
            assign(d, "qvel", qvel.to_vec())?;
            mj.call_method1("mj_forward", (m, d))?;
            self.read(py)
        })
        .unwrap_or_else(|e| panic!("MuJoCo set_state failed: {e}"));
        // mj_resetData zeroed MuJoCo's ctrl.
        self.ctrl.fill(0.0);
        self.stepped = false;
    }

    fn step(&mut self, ctrl: &[f64]) {
        self.ctrl = ctrl.to_vec();
        let nstep = self.model.frame_skip;
        Python::attach(|py| -> PyResult<()> {
            let (mj, m, d) = (self.mj.bind(py), self.m.bind(py), self.d.bind(py));
            assign(d, "ctrl", ctrl.to_vec())?;
            mj.call_method1("mj_step", (m, d, nstep))?;
            self.read(py)
        })
        .unwrap_or_else(|e| panic!("MuJoCo step failed: {e}"));
        self.stepped = true;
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

    fn xpos(&self, body: usize) -> Vec3 {
        self.xpos[body]
    }

    /// `mj_rnePostConstraint`'s `cfrc_ext` (what Gymnasium's v5 envs call after a step), moved
    /// from each body's root's `subtree_com` to the origin.
    fn contact_wrenches(&self) -> Vec<Wrench> {
        let nbody = self.model.nbody();
        if !self.stepped {
            return vec![[0.0; 6]; nbody];
        }
        type Rows = Vec<Vec<f64>>;
        let (cfrc, com, root) = Python::attach(|py| -> PyResult<(Rows, Rows, Vec<usize>)> {
            let (mj, m, d) = (self.mj.bind(py), self.m.bind(py), self.d.bind(py));
            mj.call_method1("mj_rnePostConstraint", (m, d))?;
            Ok((
                d.getattr("cfrc_ext")?.call_method0("tolist")?.extract()?,
                d.getattr("subtree_com")?.call_method0("tolist")?.extract()?,
                m.getattr("body_rootid")?.call_method0("tolist")?.extract()?,
            ))
        })
        .unwrap_or_else(|e| panic!("MuJoCo mj_rnePostConstraint failed: {e}"));
        (0..nbody)
            .map(|b| {
                let (w, c) = (&cfrc[b], &com[root[b]]);
                let f = [w[3], w[4], w[5]];
                let cf = cross([c[0], c[1], c[2]], f);
                [w[0] + cf[0], w[1] + cf[1], w[2] + cf[2], f[0], f[1], f[2]]
            })
            .collect()
    }

    fn clone_box(&self) -> Box<dyn Physics> {
        let d = Python::attach(|py| -> PyResult<Py<PyAny>> {
            Ok(py.import("copy")?.call_method1("copy", (self.d.bind(py),))?.unbind())
        })
        .unwrap_or_else(|e| panic!("MuJoCo data copy failed: {e}"));
        Box::new(Self {
            model: self.model.clone(),
            mj: Python::attach(|py| self.mj.clone_ref(py)),
            m: Python::attach(|py| self.m.clone_ref(py)),
            d,
            qpos: self.qpos.clone(),
            qvel: self.qvel.clone(),
            xpos: self.xpos.clone(),
            ctrl: self.ctrl.clone(),
            stepped: self.stepped,
        })
    }
}
