//! `spg.SetPointGenerator`: the SPG stepped from Python.

use std::sync::{Mutex, MutexGuard};

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::{Map, Value};
use spg_core::StepOutcome;

use crate::convert::{NotSceneData, finite_number, joint_vector, to_json};
use crate::errors::{SceneError, SpgError, scene_error};
use crate::scene::Scene;

/// What the arguments of `SetPointGenerator(...)` are called in its errors (the scene format's
/// keys they stand for are renamed back).
const ARGUMENTS: &str = "SetPointGenerator()";

/// The hierarchical set-point generator: reads the measured joint state every ΔT and returns
/// the set-point q_v that a joint-impedance robot `τ = K(q_v − q) − D q̇ + τ_g` should hold.
///
/// Build one from a scene (`SetPointGenerator.from_scene(scene)`) or from its parts:
///
///     SetPointGenerator("robot.urdf", q0=[...], stiffness=600.0, acceleration_limit=10.0,
///                       stack=[{"name": "pose", "tasks": [...]}], dt=0.002)
///
/// where every argument after the URDF has the shape of the scene format's key of the same
/// name (`[robot]`, `[robot.ifc]` as `ifc` (the robot whose rotor inertia a `damping_ratio`
/// counts), `[spg]`, `[[levels]]` as `stack`, `[[obstacles]]`; see scenes/README.md), and
/// what is not given takes the scene format's default. Then call `step(t, q, qdot)` once per
/// period. The GIL is released while it steps.
///
/// `phases=[{"name": ..., "activate": [...], "deactivate": [...], "tasks": {...}}, ...]` (the
/// scene format's `[[phases]]` without exits) builds one stack per phase, the first active, for
/// a state machine of your own: `switch(phase, t)` changes the stack between steps, bumplessly
/// and without allocating; a scene's phases come with `from_scene`.
#[pyclass(name = "SetPointGenerator", module = "spg", frozen)]
pub struct SetPointGenerator {
    /// The generator; locked by the thread that steps or reads it (with the GIL released while
    /// it steps, so that a thread waiting for it never holds the GIL the stepping thread needs).
    spg: Mutex<spg_core::SetPointGenerator>,
    dof: usize,
    /// The phases' names, one per stack (empty: one stack, no phases).
    phases: Vec<String>,
}

impl SetPointGenerator {
    fn new_from(spg: spg_core::SetPointGenerator, phases: Vec<String>) -> SetPointGenerator {
        SetPointGenerator {
            dof: spg.model().dof(),
            spg: Mutex::new(spg),
            phases,
        }
    }

    fn lock(&self) -> PyResult<MutexGuard<'_, spg_core::SetPointGenerator>> {
        self.spg
            .lock()
            .map_err(|_| SpgError::new_err("the set-point generator panicked in an earlier call"))
    }
}

/// An argument's scene key as the argument's name: `robot.stiffness[2]` → `stiffness[2]`,
/// `spg.tank.max` → `tank.max`, `levels[0]…` → `stack[0]…`.
fn argument_key(key: &str) -> String {
    if let Some(rest) = key.strip_prefix("levels") {
        return format!("stack{rest}");
    }
    key.strip_prefix("robot.")
        .or_else(|| key.strip_prefix("spg."))
        .unwrap_or(key)
        .to_string()
}

#[pymethods]
impl SetPointGenerator {
    /// A generator for the URDF at `urdf` (a path) from the scene format's pieces; see the class
    /// documentation. Raises `spg.SceneError` naming the argument at fault.
    #[new]
    #[pyo3(signature = (urdf, *, q0, stiffness, acceleration_limit, stack, base = None, tip = None,
        damping = None, damping_ratio = None, limits = None, dt = None, rho = None, solver = None,
        tank = None, obstacles = None, ifc = None, phases = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        urdf: std::path::PathBuf,
        q0: &Bound<'_, PyAny>,
        stiffness: &Bound<'_, PyAny>,
        acceleration_limit: &Bound<'_, PyAny>,
        stack: &Bound<'_, PyAny>,
        base: Option<String>,
        tip: Option<String>,
        damping: Option<&Bound<'_, PyAny>>,
        damping_ratio: Option<f64>,
        limits: Option<&Bound<'_, PyAny>>,
        dt: Option<f64>,
        rho: Option<f64>,
        solver: Option<String>,
        tank: Option<&Bound<'_, PyAny>>,
        obstacles: Option<&Bound<'_, PyAny>>,
        ifc: Option<&Bound<'_, PyAny>>,
        phases: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<SetPointGenerator> {
        let bad =
            |e: NotSceneData| SceneError::new_err(format!("{ARGUMENTS}: {}: {}", e.key, e.reason));
        let mut robot = Map::new();
        robot.insert("urdf".into(), Value::String(urdf.display().to_string()));
        let given = [
            ("q0", Some(q0)),
            ("stiffness", Some(stiffness)),
            ("acceleration_limit", Some(acceleration_limit)),
            ("damping", damping),
            ("limits", limits),
            ("ifc", ifc),
        ];
        for (key, value) in given {
            if let Some(v) = value {
                robot.insert(key.into(), to_json(v, key).map_err(bad)?);
            }
        }
        if let Some(b) = base {
            robot.insert("base".into(), Value::String(b));
        }
        if let Some(t) = tip {
            robot.insert("tip".into(), Value::String(t));
        }
        if let Some(z) = damping_ratio {
            robot.insert(
                "damping_ratio".into(),
                finite_number(z, "damping_ratio").map_err(bad)?,
            );
        }
        let mut spg = Map::new();
        if let Some(dt) = dt {
            spg.insert("dt".into(), finite_number(dt, "dt").map_err(bad)?);
        }
        if let Some(rho) = rho {
            spg.insert("rho".into(), finite_number(rho, "rho").map_err(bad)?);
        }
        if let Some(s) = solver {
            spg.insert("solver".into(), Value::String(s));
        }
        if let Some(t) = tank {
            spg.insert("tank".into(), to_json(t, "tank").map_err(bad)?);
        }
        let mut document = Map::new();
        document.insert("robot".into(), Value::Object(robot));
        document.insert("spg".into(), Value::Object(spg));
        document.insert("levels".into(), to_json(stack, "stack").map_err(bad)?);
        if let Some(o) = obstacles {
            document.insert("obstacles".into(), to_json(o, "obstacles").map_err(bad)?);
        }
        // A scene needs a run; the generator never uses it.
        document.insert("run".into(), serde_json::json!({ "duration": 1.0 }));
        let scene = spg_workbench::scene::Scene::from_json(ARGUMENTS, Value::Object(document))
            .map_err(|mut e| {
                e.key = argument_key(&e.key);
                scene_error(&e)
            })?;
        let base = scene.spg_generator().map_err(|e| scene_error(&e))?;
        let Some(phases) = phases else {
            return Ok(SetPointGenerator::new_from(base, Vec::new()));
        };
        let phases: Vec<spg_workbench::skill::format::PhaseSpec> = {
            let value = to_json(phases, "phases").map_err(bad)?;
            serde_path_to_error::deserialize(value).map_err(|e| {
                let key = e.path().to_string();
                SceneError::new_err(format!(
                    "{ARGUMENTS}: phases{}: {}",
                    if key == "." {
                        String::new()
                    } else {
                        format!(".{key}")
                    },
                    e.into_inner()
                ))
            })?
        };
        let stacks = spg_workbench::skill::phase_stacks(
            std::path::Path::new(ARGUMENTS),
            &phases,
            &scene.stack,
            base.report(),
        )
        .map_err(|e| scene_error(&e))?;
        let spg = scene
            .spg_generator_with(stacks)
            .map_err(|e| scene_error(&e))?;
        Ok(SetPointGenerator::new_from(
            spg,
            phases.into_iter().map(|p| p.name).collect(),
        ))
    }

    /// The scene's generator, at its q0 (with every phase's stack, the first active, for a
    /// scene with phases).
    #[staticmethod]
    fn from_scene(scene: &Scene) -> PyResult<SetPointGenerator> {
        let spg = scene.inner.spg_generator().map_err(|e| scene_error(&e))?;
        let phases = scene.inner.application.as_ref().map_or(Vec::new(), |a| {
            a.phases.iter().map(|p| p.name.clone()).collect()
        });
        Ok(SetPointGenerator::new_from(spg, phases))
    }

    /// Makes phase `phase` (its name, or its index) the active one from time `t` on, between
    /// steps: `q_v`, the last `q̇_v` and the tank carry over, the phase's bounds run on the time
    /// since `t`, its `"initial"` and `relative` bounds start where the robot is. Raises
    /// `spg.SpgError` for a phase that does not exist.
    fn switch(&self, py: Python<'_>, phase: &Bound<'_, PyAny>, t: f64) -> PyResult<()> {
        let k = if let Ok(k) = phase.extract::<usize>() {
            k
        } else if let Ok(name) = phase.extract::<String>() {
            self.phases.iter().position(|p| *p == name).ok_or_else(|| {
                SpgError::new_err(format!(
                    "no phase '{name}' (phases: {})",
                    self.phases.join(", ")
                ))
            })?
        } else {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "phase: a phase's name or index",
            ));
        };
        let _ = py;
        self.lock()?
            .switch_stack(k, t)
            .map_err(|e| SpgError::new_err(e.to_string()))
    }

    /// The phases' names (empty without phases).
    #[getter]
    fn phases(&self) -> Vec<String> {
        self.phases.clone()
    }

    /// The active phase's index.
    #[getter]
    fn active_phase(&self) -> PyResult<usize> {
        Ok(self.lock()?.active_stack())
    }

    /// One SPG step at time `t` (s) with the measured joint positions `q` and, if known, the
    /// velocities `qdot` (else estimated from the previous `q`). Returns the new set-point q_v
    /// (a new array).
    ///
    /// `q` and `qdot` may be any array-like of `dof` numbers (float or integer, contiguous or
    /// not); another length raises `spg.SpgError`, a non-numeric array `TypeError`/`ValueError`.
    /// A state holding NaN or infinity is not an error: as in Rust, the step holds the set-point
    /// (q̇_v = 0, tank untouched) and `report()["outcome"]` says why.
    #[pyo3(signature = (t, q, qdot = None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        q: &Bound<'py, PyAny>,
        qdot: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        // Copied out while the GIL is held; the step then runs without it.
        let mut state = vec![0.0; 2 * self.dof];
        let (q_buf, qdot_buf) = state.split_at_mut(self.dof);
        joint_vector(q, "q", q_buf)?;
        if let Some(v) = qdot {
            joint_vector(v, "qdot", qdot_buf)?;
        }
        let has_qdot = qdot.is_some();
        let q_v = py.detach(|| {
            let mut spg = self.lock()?;
            spg.step(t, q_buf, has_qdot.then_some(&*qdot_buf));
            let q_v = spg.q_v().to_vec();
            drop(spg);
            Ok::<_, PyErr>(q_v)
        })?;
        Ok(PyArray1::from_vec(py, q_v))
    }

    /// What the last step did, as a dict: `t`, `outcome` (`Solved`, `Fallback { .. }` or
    /// `Held { reason }`, as `spg step` prints it), `levels` (name, status, solver,
    /// iterations, hot start, working set, slack norm, q̇_v), `tasks` (name, type, level,
    /// frame, σ, bounds, slack, crossed rows), `joint_bounds` (per joint: the q̇_v bounds and
    /// what set each — tank, position, braking, velocity, acceleration), `qdot_v`, `q_v_start`,
    /// `q_v`, `tau_s`, `h_s` (the static tip wrench estimate), `tank_energy`, `seconds`.
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let spg = self.lock()?;
        step_report(py, spg.report())
    }

    /// The current set-point q_v (rad).
    #[getter]
    fn q_v<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, self.lock()?.q_v()))
    }

    /// The last applied q̇_v (rad/s).
    #[getter]
    fn qdot_v<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, self.lock()?.qdot_v()))
    }

    /// Tank energy per joint (J).
    #[getter]
    fn tank_energy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, self.lock()?.tank_energy()))
    }

    /// The last step's static tip wrench estimate `h_s = J⁺ᵀ K (q_v − q)` (base axes: force in
    /// N, then moment in Nm, that the springs exert on the environment).
    #[getter]
    fn h_s<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, &self.lock()?.report().tip_wrench))
    }

    /// The band the robot's known joint friction can hide in `h_s`, per component (N, Nm;
    /// zeros where the scene's robot has none): the true wrench lies within `h_s ± h_s_band` up
    /// to the arm's dynamics and the damper.
    #[getter]
    fn h_s_band<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(
            py,
            &self.lock()?.report().tip_wrench_band,
        ))
    }

    /// The last step's wall time inside Rust (s): what a call to `step` costs beyond it is the
    /// binding's.
    #[getter]
    fn step_seconds(&self) -> PyResult<f64> {
        Ok(self.lock()?.report().seconds)
    }

    /// Number of joints.
    #[getter]
    fn dof(&self) -> usize {
        self.dof
    }

    /// The SPG period ΔT (s): call `step` once per period.
    #[getter]
    fn dt(&self) -> PyResult<f64> {
        Ok(self.lock()?.config().dt)
    }

    /// The joint stiffness K (Nm/rad) the generator assumes the robot holds.
    #[getter]
    fn stiffness<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, &self.lock()?.config().stiffness))
    }

    /// The joint damping D (Nm s/rad) the generator assumes the robot applies.
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, &self.lock()?.config().damping))
    }

    /// The chain's joint names (URDF), base to tip.
    #[getter]
    fn joint_names(&self) -> PyResult<Vec<String>> {
        Ok(self
            .lock()?
            .model()
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect())
    }

    fn __repr__(&self) -> PyResult<String> {
        let spg = self.lock()?;
        Ok(format!(
            "SetPointGenerator({} joints, {} levels, dt = {} s)",
            self.dof,
            spg.stack().levels.len(),
            spg.config().dt
        ))
    }
}

/// The step report as a dict of numbers, strings and arrays.
fn step_report<'py>(py: Python<'py>, r: &spg_core::StepReport) -> PyResult<Bound<'py, PyDict>> {
    let array = |v: &[f64]| PyArray1::from_slice(py, v);
    let d = PyDict::new(py);
    d.set_item("t", r.t)?;
    d.set_item("outcome", format!("{:?}", r.outcome))?;
    let held = match &r.outcome {
        StepOutcome::Held { reason } => Some(reason.clone()),
        _ => None,
    };
    d.set_item("held_reason", held)?;
    let levels = PyList::empty(py);
    for l in &r.levels {
        let level = PyDict::new(py);
        level.set_item("name", &l.name)?;
        level.set_item("status", format!("{:?}", l.status))?;
        level.set_item("solver", l.solver.name())?;
        level.set_item(
            "active_set_failure",
            l.active_set_failure.map(|f| format!("{f:?}")),
        )?;
        level.set_item("iterations", l.iterations)?;
        level.set_item("hot_started", l.hot_started)?;
        level.set_item("working_set", l.working_set)?;
        level.set_item("relaxed", l.relaxed)?;
        level.set_item("slack_norm", l.slack_norm)?;
        level.set_item("seconds", l.seconds)?;
        level.set_item("qdot_v", array(&l.solution))?;
        levels.append(level)?;
    }
    d.set_item("levels", levels)?;
    let tasks = PyList::empty(py);
    for t in &r.tasks {
        let task = PyDict::new(py);
        task.set_item("name", &t.name)?;
        task.set_item("type", t.kind.name())?;
        task.set_item("level", t.level)?;
        task.set_item("frame", t.frame.clone())?;
        task.set_item("sigma", array(&t.sigma))?;
        task.set_item("lower", array(&t.lower))?;
        task.set_item("upper", array(&t.upper))?;
        task.set_item("slack", array(&t.slack))?;
        task.set_item("crossed", t.crossed.clone())?;
        tasks.append(task)?;
    }
    d.set_item("tasks", tasks)?;
    let bounds = PyList::empty(py);
    for b in &r.joint_bounds {
        let bound = PyDict::new(py);
        bound.set_item("lower", b.lower)?;
        bound.set_item("upper", b.upper)?;
        bound.set_item("lower_source", format!("{:?}", b.lower_source))?;
        bound.set_item("upper_source", format!("{:?}", b.upper_source))?;
        bounds.append(bound)?;
    }
    d.set_item("joint_bounds", bounds)?;
    d.set_item("qdot_v", array(&r.qdot_v))?;
    d.set_item("q_v_start", array(&r.q_v_start))?;
    d.set_item("q_v", array(&r.q_v))?;
    d.set_item("tau_s", array(&r.tau_s))?;
    d.set_item("h_s", array(&r.tip_wrench))?;
    d.set_item("h_s_band", array(&r.tip_wrench_band))?;
    d.set_item("tank_energy", array(&r.tank_energy))?;
    d.set_item("seconds", r.seconds)?;
    Ok(d)
}
