//! `spg.replay`: a robot's run replayed on its scene's simulated robot, as `spg replay` does,
//! returned as arrays.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spg_workbench::replay as workbench;
use spg_workbench::replay::{Mode, ReplayError, ReplayOutputs, RobotRecord};

use crate::convert::to_python;
use crate::errors::{SpgError, run_error, scene_error};

fn replay_error(e: ReplayError) -> PyErr {
    match e {
        ReplayError::Scene(s) => scene_error(&s),
        other => SpgError::new_err(other.to_string()),
    }
}

/// Replays a robot's run (`spg drive`'s recording or summary) on the scene's simulated robot:
/// `mode` `"open"` (the recorded set-points) or `"closed"` (the scene's SPG on it). Returns a
/// dict: `comparison` (what `<scene>.replay.json` holds), `t` (s), and per side (`robot`,
/// `simulation`) `q`, `qdot` and `h_s` as 2-D arrays (one row per step), and
/// `simulation_contact` where the simulation measures one. `self_check` replays a run of the
/// simulator itself; `out` writes the replay's files there (`record`, `plot` as `spg replay`).
#[pyfunction]
#[pyo3(signature = (recording, scene = None, mode = "open", self_check = false, out = None, record = true, plot = false))]
#[allow(clippy::too_many_arguments)]
pub fn replay<'py>(
    py: Python<'py>,
    recording: PathBuf,
    scene: Option<PathBuf>,
    mode: &str,
    self_check: bool,
    out: Option<PathBuf>,
    record: bool,
    plot: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let mode = match mode {
        "open" => Mode::OpenLoop,
        "closed" => Mode::ClosedLoop,
        other => {
            return Err(SpgError::new_err(format!(
                "mode: \"open\" or \"closed\", not {other:?}"
            )));
        }
    };
    let result = py.detach(|| -> PyResult<_> {
        let run = RobotRecord::load(&recording, self_check).map_err(replay_error)?;
        let scene = spg_workbench::scene::Scene::load(scene.as_ref().unwrap_or(&run.scene_file))
            .map_err(|e| scene_error(&e))?;
        let result = workbench::replay(&scene, &run, mode).map_err(replay_error)?;
        if let Some(out) = &out {
            std::fs::create_dir_all(out).map_err(|e| {
                SpgError::new_err(format!(
                    "{}: cannot create the output folder: {e}",
                    out.display()
                ))
            })?;
            workbench::write_replay(
                &result,
                &scene,
                &ReplayOutputs {
                    out: out.clone(),
                    record,
                    plot,
                },
            )
            .map_err(|e| run_error(&e))?;
        }
        Ok(result)
    })?;
    let d = PyDict::new(py);
    let comparison =
        serde_json::to_value(&result.comparison).map_err(|e| SpgError::new_err(e.to_string()))?;
    d.set_item("comparison", to_python(py, &comparison)?)?;
    d.set_item("t", PyArray1::from_slice(py, &result.times))?;
    let rows = |name: &str, v: &Vec<Vec<f64>>| {
        PyArray2::from_vec2(py, v).map_err(|e| SpgError::new_err(format!("{name}: {e}")))
    };
    for (side, trace) in [("robot", &result.robot), ("simulation", &result.simulation)] {
        let s = PyDict::new(py);
        s.set_item("q", rows("q", &trace.q)?)?;
        s.set_item("qdot", rows("qdot", &trace.qdot)?)?;
        s.set_item("h_s", rows("h_s", &trace.h_s)?)?;
        d.set_item(side, s)?;
    }
    if let Some(c) = &result.simulation.contact {
        d.set_item("simulation_contact", rows("contact", c)?)?;
    }
    Ok(d.into_any())
}
