//! `spg.identify`: the scene's simulated drives fitted to a robot's runs, as `spg identify`
//! does, returned as a dict with arrays.

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spg_identify::{IdentifyError, Options};
use spg_workbench::replay::{ReplayError, RobotRecord};

use crate::convert::to_python;
use crate::errors::{SpgError, scene_error};

fn error(e: IdentifyError) -> PyErr {
    match e {
        IdentifyError::Replay(ReplayError::Scene(s)) => scene_error(&s),
        other => SpgError::new_err(other.to_string()),
    }
}

/// Fits the drives (`params`: any of `"armature"`, `"coulomb"`, `"viscous"`; all by default;
/// `"latency"` the controller's set-point latency too, by profile)
/// of the scene's simulated robot to the robot's runs `recordings` (recordings or summaries of
/// `spg drive`), from the scene's preset (`scene`: default the first run's). Returns a dict:
/// `estimates` (a list of dicts: parameter, joint, stock, value, std_error, …), per parameter
/// an array of its fitted values per joint (`armature`, …) and of their standard errors
/// (`armature_std_error`, …), `rms_before` and `rms_after` (rad), with `"latency"` the
/// latency kept (s) and its profile (`latency_profile`: latencies tried, their RMS). `out` writes the preset file
/// there; `self_check` fits runs of the simulation too. The GIL is released while it fits.
#[pyfunction]
#[pyo3(signature = (recordings, scene = None, params = None, out = None, max_iterations = 20, self_check = false))]
pub fn identify<'py>(
    py: Python<'py>,
    recordings: Vec<PathBuf>,
    scene: Option<PathBuf>,
    params: Option<Vec<String>>,
    out: Option<PathBuf>,
    max_iterations: usize,
    self_check: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let mut options = match params {
        None => Options::default(),
        Some(names) => Options::fitting(&names).map_err(error)?,
    };
    options.max_iterations = max_iterations;
    let params = options.params.clone();
    let id = py.detach(|| -> PyResult<_> {
        let records = recordings
            .iter()
            .map(|r| RobotRecord::load(r, self_check))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| error(e.into()))?;
        let Some(first) = records.first() else {
            return Err(SpgError::new_err("recordings: give at least one"));
        };
        let scene = spg_workbench::scene::Scene::load(scene.as_ref().unwrap_or(&first.scene_file))
            .map_err(|e| scene_error(&e))?;
        let id = spg_identify::identify(&scene, &records, &options).map_err(error)?;
        if let Some(out) = &out {
            spg_identify::preset::write(&id, out).map_err(error)?;
        }
        Ok(id)
    })?;
    let d = PyDict::new(py);
    let value = serde_json::to_value(&id).map_err(|e| SpgError::new_err(e.to_string()))?;
    d.set_item("estimates", to_python(py, &value["estimates"])?)?;
    for p in &params {
        let of = |f: &dyn Fn(&spg_identify::Estimate) -> f64| -> Vec<f64> {
            id.estimates
                .iter()
                .filter(|e| e.parameter == *p)
                .map(f)
                .collect()
        };
        d.set_item(p.name(), PyArray1::from_vec(py, of(&|e| e.value)))?;
        d.set_item(
            format!("{}_std_error", p.name()),
            PyArray1::from_vec(py, of(&|e| e.std_error)),
        )?;
    }
    if let Some(l) = &id.latency {
        d.set_item("latency", l.value)?;
        d.set_item("latency_profile", to_python(py, &value["latency"])?)?;
    }
    d.set_item("rms_before", id.rms_before)?;
    d.set_item("rms_after", id.rms_after)?;
    d.set_item("termination", &id.termination)?;
    Ok(d.into_any())
}
