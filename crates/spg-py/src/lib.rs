//! `spg`, the Python package: the set-point generator and the workbench's scenes, runs and
//! recordings from Python (PyO3; built by maturin, `pip install ./crates/spg-py`).
//!
//! - `spg.Scene` (`scene.rs`): a scene file (or TOML text) loaded and checked as `spg check`
//!   does, run as `spg run` runs it (same outputs, same summary);
//! - `spg.SetPointGenerator` (`generator.rs`): the SPG stepped from Python — NumPy arrays in and
//!   out, the GIL released while it steps, so it sits inside someone else's simulator or loop;
//! - `spg.read_summary`, `spg.read_series` (`results.rs`): summaries and recorded series read
//!   back as dicts and arrays;
//! - `spg.replay` (`replay.rs`): a robot's run replayed on its scene's simulated robot, the two
//!   sides as arrays; `spg.identify` (`identify.rs`): its drives fitted to such runs;
//! - `errors.rs`: `spg.SceneError` and `spg.SpgError` (both `ValueError`s), carrying the CLI's
//!   messages.
//!
//! A thin layer: every check, default and message comes from the crates underneath (the scene
//! reader, the SPG); nothing here computes what they compute. Nothing depends on this crate.

mod convert;
mod errors;
mod generator;
mod identify;
mod replay;
mod results;
mod scene;

use pyo3::prelude::*;

/// Hierarchical set-point generation for joint-impedance robots (spg-workbench).
///
/// `Scene` loads and runs scene files; `SetPointGenerator` steps the SPG from your own loop;
/// `read_summary` and `read_series` read a run's outputs back.
#[pymodule]
fn spg(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SceneError", py.get_type::<errors::SceneError>())?;
    m.add("SpgError", py.get_type::<errors::SpgError>())?;
    m.add_class::<scene::Scene>()?;
    m.add_class::<generator::SetPointGenerator>()?;
    m.add_function(wrap_pyfunction!(results::read_summary, m)?)?;
    m.add_function(wrap_pyfunction!(results::read_series, m)?)?;
    m.add_function(wrap_pyfunction!(replay::replay, m)?)?;
    m.add_function(wrap_pyfunction!(identify::identify, m)?)?;
    Ok(())
}
