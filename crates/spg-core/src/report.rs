//! What one SPG step did: per level, per task, per joint.

use crate::config::SolverKind;
pub use crate::limits::BoundSource;
use crate::qp::{LevelOutcome, SolveFailure, SolveStatus};

/// How a level fared this step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LevelStatus {
    /// Not reached (a higher level failed, or the step was held).
    #[default]
    Skipped,
    /// Solved.
    Solved,
    /// Solved to reduced accuracy.
    AlmostSolved,
    /// Not solved by any solver; why the last one failed.
    Failed(SolveFailure),
}

impl From<SolveStatus> for LevelStatus {
    fn from(s: SolveStatus) -> LevelStatus {
        match s {
            SolveStatus::Solved => LevelStatus::Solved,
            SolveStatus::AlmostSolved => LevelStatus::AlmostSolved,
            SolveStatus::Failed(f) => LevelStatus::Failed(f),
        }
    }
}

/// One level's solve.
#[derive(Debug, Default)]
pub struct LevelReport {
    /// The level's name.
    pub name: String,
    /// Status.
    pub status: LevelStatus,
    /// The solver whose answer the level uses.
    pub solver: SolverKind,
    /// Why the active-set method handed the level to Clarabel, if it did (the step's
    /// "Clarabel fallback").
    pub active_set_failure: Option<SolveFailure>,
    /// Iterations of every attempt: working-set factorisations of the active-set method plus
    /// interior-point iterations of Clarabel.
    pub iterations: u32,
    /// Whether the active-set method reached its answer from the previous step's working set.
    pub hot_started: bool,
    /// Constraints in the active-set method's final working set (0 when Clarabel solved).
    pub working_set: usize,
    /// Whether Clarabel solved the level only with the higher levels held
    /// [`crate::qp::RELAXED_HOLD_FACTOR`] times more loosely.
    pub relaxed: bool,
    /// Euclidean norm of the level's optimal slack `s*`.
    pub slack_norm: f64,
    /// Wall time of the level's solves (s).
    pub seconds: f64,
    /// The level's `q̇_v` (valid when solved).
    pub solution: Vec<f64>,
}

impl LevelReport {
    /// Takes over how the level's solvers fared.
    pub(crate) fn record(&mut self, outcome: &LevelOutcome) {
        self.status = outcome.status.into();
        self.solver = outcome.solver;
        self.active_set_failure = outcome.active_set_failure;
        self.iterations = outcome.iterations;
        self.hot_started = outcome.hot_started;
        self.working_set = outcome.working_set;
        self.relaxed = outcome.relaxed;
        self.seconds = outcome.seconds;
    }

    /// Marks the level as not reached this step, clearing what a solve would have reported.
    pub(crate) fn skip(&mut self) {
        self.status = LevelStatus::Skipped;
        self.active_set_failure = None;
        self.iterations = 0;
        self.hot_started = false;
        self.working_set = 0;
        self.relaxed = false;
        self.slack_norm = 0.0;
        self.seconds = 0.0;
    }
}

/// One task's value and bounds (in its subspace coordinates).
#[derive(Debug)]
pub struct TaskReport {
    /// The task's name.
    pub name: String,
    /// Its type.
    pub kind: crate::task::TaskKind,
    /// Its priority level (0 = highest).
    pub level: usize,
    /// Its subspace `S` (constant; the rows below are `Sᵀσ` etc.).
    pub subspace: crate::Subspace,
    /// The robot frame (URDF link) of a Cartesian or distance task.
    pub frame: Option<String>,
    /// `σ` at this step, before the increment.
    pub sigma: Vec<f64>,
    /// `σ_m` (−∞ where unbounded).
    pub lower: Vec<f64>,
    /// `σ_M` (+∞ where unbounded).
    pub upper: Vec<f64>,
    /// The level's optimal slack for this task's rows.
    pub slack: Vec<f64>,
    /// Rows whose β-bounds crossed this step and were reconciled to their centre
    /// ([`crate::task::reconcile`]).
    pub crossed: Vec<bool>,
    /// Whether the task takes part in the active stack ([`crate::TaskSpec::active`]); an
    /// inactive task's bounds read ±∞.
    pub active: bool,
}

impl TaskReport {
    /// Number of rows reconciled this step.
    pub fn crossed_rows(&self) -> usize {
        self.crossed.iter().filter(|&&c| c).count()
    }
}

/// The bounds on one joint's `q̇_v` and what set them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointBoundReport {
    /// `q̇_vm`.
    pub lower: f64,
    /// `q̇_vM`.
    pub upper: f64,
    /// What set `q̇_vm`.
    pub lower_source: BoundSource,
    /// What set `q̇_vM`.
    pub upper_source: BoundSource,
}

/// What the step did with the set-point.
#[derive(Debug, PartialEq, Default)]
pub enum StepOutcome {
    /// Every level solved.
    #[default]
    Solved,
    /// Level `failed_level` was not solved: the step used the solution of the level above it
    /// (or `q̇_v = 0` for the first level) and skipped the levels below.
    Fallback {
        /// Index of the level that failed.
        failed_level: usize,
    },
    /// The input was unusable; the set-point was held (`q̇_v = 0`) and the tank left alone.
    Held {
        /// Why.
        reason: String,
    },
}

/// The report of one [`crate::SetPointGenerator::step`]. Its buffers are reused step after step.
#[derive(Debug, Default)]
pub struct StepReport {
    /// Step time (s).
    pub t: f64,
    /// What happened.
    pub outcome: StepOutcome,
    /// Per level, highest priority first.
    pub levels: Vec<LevelReport>,
    /// Per task, in stack order.
    pub tasks: Vec<TaskReport>,
    /// The `q̇_v` bounds per joint.
    pub joint_bounds: Vec<JointBoundReport>,
    /// The applied `q̇_v`.
    pub qdot_v: Vec<f64>,
    /// The set-point the step started from: the task values `σ`, `τ_s`, `tip_wrench` and
    /// [`crate::SetPointGenerator::virtual_data`] belong to it.
    pub q_v_start: Vec<f64>,
    /// The new set-point `q_v` after the step.
    pub q_v: Vec<f64>,
    /// `τ_s = K(q_v − q)` at the step's start.
    pub tau_s: Vec<f64>,
    /// The static wrench estimate at the robot's tip, `h_s = J(q)⁺ᵀ τ_s` (damped Moore–Penrose),
    /// base axes: force (N) then moment (Nm) the springs exert on the environment.
    pub tip_wrench: [f64; 6],
    /// The band the robot's known joint friction can hide in `tip_wrench`, per component (N,
    /// Nm; zeros where none is known): the true wrench lies within `tip_wrench ± band` up to the
    /// arm's dynamics and the damper ([`crate::JointFriction`]).
    pub tip_wrench_band: [f64; 6],
    /// Tank energy `E_r` per joint after the step (J).
    pub tank_energy: Vec<f64>,
    /// Wall time of the whole step (s): input check, kinematics, tasks, bounds, solves, report.
    pub seconds: f64,
}

impl StepReport {
    /// Total wall time of the level solves this step (s).
    pub fn qp_seconds(&self) -> f64 {
        self.levels.iter().map(|l| l.seconds).sum()
    }

    /// Levels that the active-set method handed to Clarabel this step.
    pub fn clarabel_fallbacks(&self) -> usize {
        self.levels
            .iter()
            .filter(|l| l.active_set_failure.is_some())
            .count()
    }
}

// Clones that reuse the target's buffers (`clone_from`): an observer that copies every step's
// report into a buffer of its own (to hand it to another thread) allocates nothing once the
// buffer has had one report of the same shape.

impl Clone for LevelReport {
    fn clone(&self) -> LevelReport {
        let mut r = LevelReport::default();
        r.clone_from(self);
        r
    }

    fn clone_from(&mut self, s: &LevelReport) {
        self.name.clone_from(&s.name);
        self.status = s.status;
        self.solver = s.solver;
        self.active_set_failure = s.active_set_failure;
        self.iterations = s.iterations;
        self.hot_started = s.hot_started;
        self.working_set = s.working_set;
        self.relaxed = s.relaxed;
        self.slack_norm = s.slack_norm;
        self.seconds = s.seconds;
        self.solution.clone_from(&s.solution);
    }
}

impl Clone for TaskReport {
    fn clone(&self) -> TaskReport {
        TaskReport {
            name: self.name.clone(),
            kind: self.kind,
            level: self.level,
            subspace: self.subspace.clone(),
            frame: self.frame.clone(),
            sigma: self.sigma.clone(),
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            slack: self.slack.clone(),
            crossed: self.crossed.clone(),
            active: self.active,
        }
    }

    fn clone_from(&mut self, s: &TaskReport) {
        self.name.clone_from(&s.name);
        self.kind = s.kind;
        self.level = s.level;
        self.subspace.clone_from(&s.subspace);
        self.frame.clone_from(&s.frame);
        self.sigma.clone_from(&s.sigma);
        self.lower.clone_from(&s.lower);
        self.active = s.active;
        self.upper.clone_from(&s.upper);
        self.slack.clone_from(&s.slack);
        self.crossed.clone_from(&s.crossed);
    }
}

impl Clone for StepOutcome {
    fn clone(&self) -> StepOutcome {
        match self {
            StepOutcome::Solved => StepOutcome::Solved,
            StepOutcome::Fallback { failed_level } => StepOutcome::Fallback {
                failed_level: *failed_level,
            },
            StepOutcome::Held { reason } => StepOutcome::Held {
                reason: reason.clone(),
            },
        }
    }

    fn clone_from(&mut self, s: &StepOutcome) {
        match (self, s) {
            (StepOutcome::Held { reason: to }, StepOutcome::Held { reason: from }) => {
                to.clone_from(from)
            }
            (to, from) => *to = from.clone(),
        }
    }
}

impl Clone for StepReport {
    fn clone(&self) -> StepReport {
        let mut r = StepReport::default();
        r.clone_from(self);
        r
    }

    fn clone_from(&mut self, s: &StepReport) {
        self.t = s.t;
        self.outcome.clone_from(&s.outcome);
        self.levels.clone_from(&s.levels);
        self.tasks.clone_from(&s.tasks);
        self.joint_bounds.clone_from(&s.joint_bounds);
        self.qdot_v.clone_from(&s.qdot_v);
        self.q_v_start.clone_from(&s.q_v_start);
        self.q_v.clone_from(&s.q_v);
        self.tau_s.clone_from(&s.tau_s);
        self.tip_wrench = s.tip_wrench;
        self.tip_wrench_band = s.tip_wrench_band;
        self.tank_energy.clone_from(&s.tank_energy);
        self.seconds = s.seconds;
    }
}
