//! The hierarchical set-point generator (SPG) of the paper, Sections III–V.
//!
//! Between a task specification and a joint-impedance (IFC) robot `τ = K(q_v − q) − D q̇ + τ_g`
//! (eq. 1), the SPG reads the measured joint state and integrates the virtual set-point `q_v`:
//! one QP per priority level (eqs. 10–13, solved by a hot-started active-set method with Clarabel
//! as reference and fallback), joint position, velocity and
//! acceleration limits shaped into bounds on `q̇_v`, and a per-joint energy tank (Sec. V) that
//! keeps the loop passive.
//!
//! The pipeline of one [`SetPointGenerator::step`]:
//! 1. check the input, estimate `q̇`, run the kinematics at `q_v` (virtual) and `q` (physical);
//! 2. evaluate every task's function `(σ, A, γ)` and dynamics (bounds, feed-forward, gain Λ);
//! 3. shape the `q̇_v` bounds from the joint limits ([`limits`]) and the tank ([`tank`]);
//! 4. solve the levels in order, each holding the higher ones at their optimal slacks ([`qp`]),
//!    each from the working set that solved it at the previous step;
//! 5. apply the increment, update the tank, integrate `q_v`, and fill the [`StepReport`].
//!
//! The stack is plain data ([`Stack`] of [`TaskSpec`]s, built once and cloneable); the generator
//! builds its runtime tasks from it and owns every per-step buffer. An application's phases are
//! several stacks of one generator ([`SetPointGenerator::with_stacks`]), swapped between steps
//! without a jump or an allocation ([`SetPointGenerator::switch_stack`]); what decides when is
//! the caller's (the workbench's monitors, or a user's own state machine).
//!
//! This crate depends on the robot model, nalgebra, clarabel and parry (the distance task's
//! geometry) only — no simulator, recorder or file format; with the optional `serde` feature the
//! stack deserialises from any serde format — so that it can drive a real robot. It must not
//! depend on rapier, rerun or the workbench.

/// The example on the repository's front page (`README.md`), compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeExample;

pub mod bound;
mod config;
mod environment;
mod error;
pub mod limits;
pub mod qp;
mod report;
mod spg;
mod subspace;
pub mod tank;
pub mod task;
mod trajectory;

pub use bound::{LevelBound, StepBound};
pub use config::{
    JointFriction, JointLimitConfig, SolverConfig, SolverKind, SpgConfig, TankConfig,
};
pub use environment::{Environment, Obstacle};
pub use error::SpgError;
pub use report::{
    BoundSource, JointBoundReport, LevelReport, LevelStatus, StepOutcome, StepReport, TaskReport,
};
pub use spg::SetPointGenerator;
pub use subspace::Subspace;
pub use task::{Bound, Bounds, FunctionSpec, Gain, Level, Stack, Task, TaskKind, TaskSpec};
pub use trajectory::Trajectory;
