//! The package's exceptions, and the Rust errors they carry.

use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;

create_exception!(
    spg,
    SceneError,
    PyValueError,
    "A scene that cannot be used (a file, TOML text, or SetPointGenerator arguments).\n\n\
     The message is the one `spg check` prints: file[:line]: key: reason. The attributes\n\
     `file`, `key`, `line` (or None) and `reason` hold its parts."
);

create_exception!(
    spg,
    SpgError,
    PyValueError,
    "The SPG or a run refused something that is not a scene problem: a joint vector of the\n\
     wrong length, a run that could not write its outputs, a recording that cannot be read.\n\
     The message is the one the `spg` program prints."
);

/// A scene error as `spg.SceneError`, its parts as attributes.
pub fn scene_error(e: &spg_workbench::scene::SceneError) -> PyErr {
    Python::attach(|py| {
        let err = SceneError::new_err(e.to_string());
        let value = err.value(py);
        // Setting attributes on a fresh exception object does not fail.
        let _ = value.setattr("file", e.file.display().to_string());
        let _ = value.setattr("key", &e.key);
        let _ = value.setattr("line", e.line);
        let _ = value.setattr("reason", &e.reason);
        err
    })
}

/// An error of the workbench's (`anyhow`, as the `spg` program prints it) as the matching
/// exception: a scene error stays a `SceneError`, a Ctrl-C that stopped a run a
/// `KeyboardInterrupt`, the rest is an `SpgError` with the whole cause chain.
pub fn run_error(e: &anyhow::Error) -> PyErr {
    if let Some(scene) = e.downcast_ref::<spg_workbench::scene::SceneError>() {
        return scene_error(scene);
    }
    SpgError::new_err(format!("{e:#}"))
}

/// The exception a run stopped by Ctrl-C ends with.
pub fn interrupted(written: &[std::path::PathBuf]) -> PyErr {
    let files: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    PyKeyboardInterrupt::new_err(format!(
        "run interrupted; outputs written as <scene>.interrupted.*: {}",
        files.join(", ")
    ))
}
