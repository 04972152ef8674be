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
//! This crate depends on the robot model, nalgebra and clarabel only — no simulator, recorder or
//! file format — so that it can drive a real robot.

mod config;
mod error;
pub mod limits;
pub mod qp;
mod report;
mod spg;
mod subspace;
pub mod tank;
pub mod task;
mod trajectory;

pub use config::{JointLimitConfig, SolverConfig, SolverKind, SpgConfig, TankConfig};
pub use error::SpgError;
pub use report::{
    BoundSource, JointBoundReport, LevelReport, LevelStatus, StepOutcome, StepReport, TaskReport,
};
pub use spg::{Level, SetPointGenerator, Stack};
pub use subspace::Subspace;
pub use task::{Bounds, Task};
pub use trajectory::Trajectory;
