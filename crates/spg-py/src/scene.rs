//! `spg.Scene`: a scene file loaded and checked, and run as `spg run` runs it.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use pyo3::exceptions::{PyKeyboardInterrupt, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use spg_robot::Geometry;
use spg_workbench::output::{RunOptions, write_run};

use crate::convert::to_python;
use crate::errors::{SpgError, interrupted, run_error, scene_error};

/// SPG steps between two looks at Python during a run (Ctrl-C, the progress callback): a few
/// milliseconds of wall time.
const STEPS_PER_CHECK: usize = 100;

/// A scene: robot, obstacles, SPG settings, task stack and run, loaded and checked.
///
/// Load one with `Scene.load(path)` or `Scene.from_toml(text)`; every problem raises
/// `spg.SceneError` with the message `spg check` prints. `scene.run()` simulates it as
/// `spg run` does and returns the summary; `SetPointGenerator.from_scene(scene)` gives its SPG.
#[pyclass(name = "Scene", module = "spg", frozen)]
pub struct Scene {
    pub(crate) inner: Arc<spg_workbench::scene::Scene>,
}

#[pymethods]
impl Scene {
    /// Reads and checks the scene file at `path` (paths in it are relative to the file).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Scene> {
        let scene = spg_workbench::scene::Scene::load(&path).map_err(|e| scene_error(&e))?;
        Ok(Scene {
            inner: Arc::new(scene),
        })
    }

    /// Checks scene TOML `text` as if it were the file at `path` (default `scene.toml` in the
    /// current folder): `path` names the scene and its outputs, anchors its relative paths and
    /// is named in errors.
    #[staticmethod]
    #[pyo3(signature = (text, path = None))]
    fn from_toml(text: &str, path: Option<PathBuf>) -> PyResult<Scene> {
        let path = path.unwrap_or_else(|| PathBuf::from("scene.toml"));
        let scene =
            spg_workbench::scene::Scene::from_text(&path, text).map_err(|e| scene_error(&e))?;
        Ok(Scene {
            inner: Arc::new(scene),
        })
    }

    /// What `spg check` reports of the scene: joints, levels, tasks, obstacles, duration (s).
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.inner;
        let d = PyDict::new(py);
        d.set_item("joints", s.model.dof())?;
        d.set_item("levels", s.file.levels.len())?;
        d.set_item("tasks", s.task_count())?;
        d.set_item("obstacles", s.sim.obstacles.len())?;
        d.set_item("duration", s.file.run.duration)?;
        Ok(d)
    }

    /// The scene's name (its file stem): outputs are `<name>.summary.json`, `<name>.rrd`, ….
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// The scene file's path.
    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.path.clone()
    }

    /// The scene's description.
    #[getter]
    fn description(&self) -> &str {
        &self.inner.file.description
    }

    /// Number of joints of the robot's chain.
    #[getter]
    fn dof(&self) -> usize {
        self.inner.model.dof()
    }

    /// The chain's joint names (URDF), base to tip.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner
            .model
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect()
    }

    /// The start configuration q0 (rad).
    #[getter]
    fn q0(&self) -> Vec<f64> {
        self.inner.file.robot.q0.clone()
    }

    /// The SPG period ΔT (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.spg.dt
    }

    /// The run's duration (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.file.run.duration
    }

    /// The obstacles in base coordinates, as dicts: `name`, `shape` (`box`, `cylinder`,
    /// `sphere`, `capsule`), `size` (a box's side lengths, m) or `radius` and `length` (m),
    /// `position` (m), `quaternion` (`[x, y, z, w]`), `friction`, `restitution`, `surface`
    /// (`None`: the engine's own contact; else a dict of the Kelvin–Voigt layer along the
    /// obstacle's normal, its local z axis: `stiffness` in N/m and `damping` in N s/m, resolved
    /// from the scene's `material`, `stiffness`, `damping` or `damping_ratio`) — to build the
    /// same world in another simulator (`assets/ifc_preset.py`, `surface_contact`).
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for o in &self.inner.sim.obstacles {
            let d = PyDict::new(py);
            d.set_item("name", &o.name)?;
            match o.shape {
                Geometry::Box { size } => {
                    d.set_item("shape", "box")?;
                    d.set_item("size", [size.x, size.y, size.z])?;
                }
                Geometry::Cylinder { radius, length } => {
                    d.set_item("shape", "cylinder")?;
                    d.set_item("radius", radius)?;
                    d.set_item("length", length)?;
                }
                Geometry::Sphere { radius } => {
                    d.set_item("shape", "sphere")?;
                    d.set_item("radius", radius)?;
                }
                Geometry::Capsule { radius, length } => {
                    d.set_item("shape", "capsule")?;
                    d.set_item("radius", radius)?;
                    d.set_item("length", length)?;
                }
            }
            let p = o.position;
            d.set_item("position", [p.x, p.y, p.z])?;
            let q = o.rotation.quaternion();
            d.set_item("quaternion", [q.i, q.j, q.k, q.w])?;
            d.set_item("friction", o.friction)?;
            d.set_item("restitution", o.restitution)?;
            match &o.surface {
                None => d.set_item("surface", py.None())?,
                Some(surface) => {
                    let layer = PyDict::new(py);
                    layer.set_item("stiffness", surface.stiffness)?;
                    layer.set_item("damping", surface.damping)?;
                    d.set_item("surface", layer)?;
                }
            }
            list.append(d)?;
        }
        Ok(list)
    }

    /// Simulates the scene as `spg run` does and returns its summary (the dict written to
    /// `<out>/<name>.summary.json`).
    ///
    /// - `duration`: seconds to simulate instead of the scene's;
    /// - `out`: the output folder (default: the scene's `run.output`), created if missing;
    /// - `record`: also write the recording `<name>.rrd` and its viewer layout `<name>.rbl`;
    /// - `progress`: called as `progress(steps_done, steps_total)` every 100 SPG steps and at
    ///   the end; an exception it raises stops the run.
    ///
    /// The GIL is released while it runs. Ctrl-C (KeyboardInterrupt) stops it like SIGINT stops
    /// `spg run`: the outputs reached are written as `<name>.interrupted.*` (earlier complete
    /// outputs stay) and the KeyboardInterrupt is raised.
    #[pyo3(signature = (duration = None, out = None, record = true, progress = None))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        duration: Option<f64>,
        out: Option<PathBuf>,
        record: bool,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        if let Some(d) = duration
            && !(d.is_finite() && d > 0.0)
        {
            return Err(SpgError::new_err(format!(
                "duration: must be positive, got {d}"
            )));
        }
        if let Some(f) = &progress
            && !f.bind(py).is_callable()
        {
            return Err(PyTypeError::new_err(format!(
                "progress: expected a callable taking (steps_done, steps_total), got {}",
                f.bind(py).get_type().name()?
            )));
        }
        let out = out.unwrap_or_else(|| self.inner.output_dir());
        std::fs::create_dir_all(&out).map_err(|e| {
            SpgError::new_err(format!(
                "{}: cannot create the output folder: {e}",
                out.display()
            ))
        })?;
        let options = RunOptions {
            out,
            duration,
            record,
            ..RunOptions::default()
        };
        let stop = AtomicBool::new(false);
        let mut raised: Option<PyErr> = None;
        let scene = &self.inner;
        let result = py.detach(|| {
            let mut look_at_python = |done: usize, total: usize| {
                if !done.is_multiple_of(STEPS_PER_CHECK) && done != total {
                    return;
                }
                Python::attach(|py| {
                    let outcome = py.check_signals().and_then(|()| match &progress {
                        Some(f) => f.call1(py, (done, total)).map(|_| ()),
                        None => Ok(()),
                    });
                    if let Err(e) = outcome {
                        raised = Some(e);
                        stop.store(true, Ordering::SeqCst);
                    }
                });
            };
            write_run(scene, &options, &mut look_at_python, &stop)
        });
        let outputs = result.map_err(|e| run_error(&e))?;
        if let Some(e) = raised {
            return Err(if e.is_instance_of::<PyKeyboardInterrupt>(py) {
                interrupted(&outputs.written)
            } else {
                e
            });
        }
        let summary =
            serde_json::to_value(&outputs.summary).map_err(|e| SpgError::new_err(e.to_string()))?;
        to_python(py, &summary)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene('{}': {} joints, {} levels, {:.1} s)",
            self.inner.path.display(),
            self.inner.model.dof(),
            self.inner.file.levels.len(),
            self.inner.file.run.duration
        )
    }
}
