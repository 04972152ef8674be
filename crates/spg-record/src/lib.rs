//! Headless rerun recordings of SPG runs: virtual and physical robot poses, wrenches, task
//! variables and tank energies, on one `sim_time` timeline.
//!
//! Not built yet: this crate is planned and will depend on `rerun` only (no simulator, no SPG
//! internals beyond plain data handed to it). Nothing in the workspace uses it so far.
