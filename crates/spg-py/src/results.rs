//! Reading a run's outputs back: its summary, and the series of its recording.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyFileNotFoundError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::to_python;
use crate::errors::SpgError;

/// Reads `<scene>.summary.json` (what `spg run` and `Scene.run` write) as a dict.
#[pyfunction]
pub fn read_summary<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let text = std::fs::read_to_string(&path).map_err(|e| {
        let message = format!("{}: cannot read the summary: {e}", path.display());
        if e.kind() == std::io::ErrorKind::NotFound {
            PyFileNotFoundError::new_err(message)
        } else {
            SpgError::new_err(message)
        }
    })?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| SpgError::new_err(format!("{}: not a summary (JSON: {e})", path.display())))?;
    let is_summary = value.as_object().is_some_and(|o| {
        ["scene", "steps", "duration"]
            .iter()
            .all(|k| o.contains_key(*k))
    });
    if !is_summary {
        return Err(SpgError::new_err(format!(
            "{}: not a summary (no scene, steps and duration keys)",
            path.display()
        )));
    }
    to_python(py, &value)
}

/// Reads the scalar series of a recording (`.rrd`): for one `entity` (e.g.
/// `"plots/tau_s"`; the leading `/` may be left out), the pair `(t, values)` — times (s) as a 1-D array and values as a
/// 2-D array, one row per time, one column per instance; without `entity`, a dict of every
/// series by entity path.
#[pyfunction]
#[pyo3(signature = (rrd, entity = None))]
pub fn read_series<'py>(
    py: Python<'py>,
    rrd: PathBuf,
    entity: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    if !rrd.exists() {
        return Err(PyFileNotFoundError::new_err(format!(
            "{}: no such recording",
            rrd.display()
        )));
    }
    let all = py
        .detach(|| spg_record::read_series(&rrd))
        .map_err(|e| SpgError::new_err(e.to_string()))?;
    let pair = |s: &spg_record::Series| -> PyResult<Bound<'py, PyAny>> {
        let t = PyArray1::from_slice(py, &s.times);
        let values = PyArray2::from_vec2(py, &s.rows).map_err(|e| {
            SpgError::new_err(format!(
                "{}: rows of unequal length in a series: {e}",
                rrd.display()
            ))
        })?;
        Ok((t, values).into_pyobject(py)?.into_any())
    };
    match entity {
        Some(name) => match all.get(&format!("/{}", name.trim_start_matches('/'))) {
            Some(s) => pair(s),
            None => {
                let known: Vec<&str> = all.keys().map(|k| k.as_str()).collect();
                Err(SpgError::new_err(format!(
                    "{}: no series '{name}'; the recording has: {}",
                    rrd.display(),
                    known.join(", ")
                )))
            }
        },
        None => {
            let d = PyDict::new(py);
            for (name, s) in &all {
                d.set_item(name, pair(s)?)?;
            }
            Ok(d.into_any())
        }
    }
}
