//! The simulated IFC robot ("IFC-robot block" of the paper's Fig. 2): a rapier3d multibody
//! loaded from the URDF, whose joints are ForceBased spring-damper motors
//! `τ = K(q_v − q) − D q̇` (clamped at the effort limit), gravity compensated exactly, touching a
//! static table and obstacles. It takes set-points `q_v` (held between SPG steps) and returns the
//! joint state, the applied torques, the contact wrenches on the tool and the energy the IFC
//! delivered.
//!
//! Depends on rapier3d, rapier3d-urdf, parry3d and the robot model; it must not depend on the
//! set-point generator or the recorder.
//!
//! # Stepping: what a setting buys and costs
//! The scenes step 1 ms with 4 solver substeps (`run.physics_dt`, `run.substeps`). Measured on the
//! project's 2-core machine, `sim_step` bench (the tool sliding on the table, readouts included,
//! all three in one run) and the test suites:
//!
//! | substeps | `sim_step` median | physics tests (`tests/physics.rs`) | workspace tests |
//! |---|---|---|---|
//! | 4 (default) | 49.0 µs | pass | pass |
//! | 2 | 26.7 µs (1.8× faster) | pass | contact stress passes; Table I b without the shuffle stalls 2.4 s instead of the rest of the run (`tests/table1.rs`) |
//! | 1 | 17.6 µs (2.8× faster) | pass | the passivity bound breaks (a joint receives 2.47 J of a 2.45 J bound), the raised table meets 97 N instead of 13.4 N (`tests/contact_stress.rs`) |
//! | 1, with 4 internal PGS iterations | — | pass | contact stress passes (the raised table's 10 ms mean force 26.3 N against 26.8 N at 4 substeps); Table I b without the shuffle stalls 3.3 s only; Active set and Clarabel drift 6 % apart on a τ_s row of Table I b (`tests/solver_equivalence.rs`) |
//!
//! So the default stays at 4: the accuracy tests of this crate alone do not see what fewer
//! substeps change in closed loop. Halving the step at 4 substeps changes the contact forces by
//! less than 0.4 % (`tests/stepping.rs`). Contact forces are readings of impulses: a step's
//! force is its impulse over `dt`, exact for sustained contact; an impact is read as the
//! accumulated [`Readout::tool_impulse`] over a window, which does not depend on `dt`.

mod config;
mod environment;
mod error;
mod readout;
mod sim;

pub use config::SimConfig;
pub use environment::{Obstacle, Shape};
pub use error::SimError;
pub use readout::{ContactReading, Readout};
pub use sim::Simulation;
