//! The QP of one priority level (eqs. 10–13) and the solvers that solve it.
//!
//! Unknowns `x = (q̇_v, s)`, `q̇_v ∈ Rⁿ`, slack `s ∈ Rᵐ` of the level's own m rows:
//! ```text
//! min ½ sᵀs + ½ρ q̇_vᵀq̇_v                                       (10)
//! s.t. β_m ≤ A q̇_v − s ≤ β_M            own rows, soft           (11)
//!      β̄_m + s̄* ≤ Ā q̇_v ≤ β̄_M + s̄*      higher levels, hard      (12)
//!      q̇_vm ≤ q̇_v ≤ q̇_vM                joint limits and tank    (13)
//! ```
//! The Hessian `diag(ρI, I)` is positive definite: the problem is strictly convex and its
//! solution unique, so any solver that satisfies its KKT conditions gives *the* answer.
//!
//! A solved level's slack `s̄*` is recomputed from its solution (`A q̇* − clamp(A q̇*, β_m,
//! β_M)`), so lower levels hold exactly what it achieved, widened by the *hold band*
//! `hold_tolerance · (1 + |A q̇*|)`: an interior-point method needs a feasible set with an
//! interior, and both solvers see the same band so that they solve the same problem.
//!
//! Two [`LevelSolver`]s solve a [`LevelProblem`]:
//! - [`active_set::ActiveSetSolver`], the default: a dense primal active-set method hot-started
//!   from the previous step's working set; on most steps one linear solve per level.
//! - [`clarabel::ClarabelSolver`]: Clarabel's interior-point method, the reference, and the
//!   fallback where the active-set method cannot certify its answer.
//!
//! [`LevelQp`] holds both for one level and applies the policy: active set, then Clarabel, then
//! (for a level with held rows) both again with the hold band [`RELAXED_HOLD_FACTOR`] times
//! wider; whatever solves the level, its slacks are written back for the levels below, and the
//! levels below hold the rows above with the band the level was solved with ([`Rows::hold`]).

pub mod active_set;
pub mod clarabel;
pub(crate) mod dense;

use std::ops::Range;
use std::time::Instant;

use nalgebra::DMatrix;

use crate::config::{SolverConfig, SolverKind};
use crate::limits::Interval;
use crate::task::RowKind;

use self::active_set::ActiveSetSolver;
use self::clarabel::ClarabelSolver;

/// The stacked task rows of all levels for one step: `β_m ≤ A q̇_v ≤ β_M` per row, and each
/// row's optimal slack once its level is solved.
#[derive(Clone, Debug)]
pub struct Rows {
    /// `A` of every row (rows × n).
    pub a: DMatrix<f64>,
    /// `β_m` (−∞ where the row has no lower side).
    pub lower: Vec<f64>,
    /// `β_M` (+∞ where the row has no upper side).
    pub upper: Vec<f64>,
    /// Which sides each row has.
    pub kinds: Vec<RowKind>,
    /// The optimal slack `s*` of each row (0 until its level is solved).
    pub slack: Vec<f64>,
    /// `1 + |A q̇*|` of each solved row: the hold band is relative to it.
    pub scale: Vec<f64>,
    /// The least half-width of each solved row's hold band for the levels below: 0 after its own
    /// level, widened when a level below it was solved only with a looser hold (the relaxed
    /// retry, or an answer of Clarabel's that leaves the band), so that the levels further down
    /// hold it with the band that level was solved with.
    pub hold: Vec<f64>,
}

impl Rows {
    /// Buffers for rows of the given kinds and n joints.
    pub fn new(kinds: Vec<RowKind>, n: usize) -> Rows {
        let m = kinds.len();
        Rows {
            a: DMatrix::zeros(m, n),
            lower: vec![0.0; m],
            upper: vec![0.0; m],
            kinds,
            slack: vec![0.0; m],
            scale: vec![1.0; m],
            hold: vec![0.0; m],
        }
    }

    /// `A q̇` of row `r`.
    pub fn value(&self, r: usize, qdot_v: &[f64]) -> f64 {
        self.a.row(r).iter().zip(qdot_v).map(|(a, v)| a * v).sum()
    }
}

/// One level's QP as a solver sees it: a view of the stacked rows (its own rows soft, the rows
/// of the levels above hard within the hold band) and the joint bounds.
#[derive(Clone)]
pub struct LevelProblem<'a> {
    rows: &'a Rows,
    own: Range<usize>,
    rho: f64,
    hold_tolerance: f64,
    joint_bounds: &'a [Interval],
}

impl<'a> LevelProblem<'a> {
    /// The level whose own rows are `own` (the rows before them are held), with regularisation
    /// `rho`, the hold band's `hold_tolerance` and the joint bounds on `q̇_v`.
    pub fn new(
        rows: &'a Rows,
        own: Range<usize>,
        rho: f64,
        hold_tolerance: f64,
        joint_bounds: &'a [Interval],
    ) -> LevelProblem<'a> {
        LevelProblem {
            rows,
            own,
            rho,
            hold_tolerance,
            joint_bounds,
        }
    }

    /// Number of joints n.
    pub fn n(&self) -> usize {
        self.rows.a.ncols()
    }

    /// `ρ` of eq. 10.
    pub fn rho(&self) -> f64 {
        self.rho
    }

    /// Indices (into the stacked rows) of the level's own rows.
    pub fn own_rows(&self) -> Range<usize> {
        self.own.clone()
    }

    /// Indices of the held rows of the levels above.
    pub fn held_rows(&self) -> Range<usize> {
        0..self.own.start
    }

    /// Row `r` of `A`.
    pub fn a(&self, r: usize, j: usize) -> f64 {
        self.rows.a[(r, j)]
    }

    /// The side kinds of row `r`.
    pub fn kind(&self, r: usize) -> RowKind {
        self.rows.kinds[r]
    }

    /// `[β_m, β_M]` of an own row (±∞ on a missing side).
    pub fn own_bounds(&self, r: usize) -> (f64, f64) {
        (self.rows.lower[r], self.rows.upper[r])
    }

    /// The interval a held row is kept in: what its level achieved, widened by the hold band
    /// (eq. 12; ±∞ on a missing side) — `hold_tolerance · (1 + |A q̇*|)`, or the row's
    /// [`Rows::hold`] where a level between has widened it.
    pub fn held_bounds(&self, r: usize) -> (f64, f64) {
        let rows = self.rows;
        let band = (self.hold_tolerance * rows.scale[r]).max(rows.hold[r]);
        (
            rows.lower[r] + rows.slack[r] - band,
            rows.upper[r] + rows.slack[r] + band,
        )
    }

    /// The bounds on `q̇_v` (eq. 13).
    pub fn joint_bounds(&self) -> &'a [Interval] {
        self.joint_bounds
    }

    /// The level's cost (eq. 10) at `q̇_v` with the best slacks, `½ρ|q̇_v|² + ½ Σ dist(a_iᵀq̇_v,
    /// [β_m, β_M])²`.
    pub fn cost(&self, qdot_v: &[f64]) -> f64 {
        let reg: f64 = qdot_v.iter().map(|v| v * v).sum();
        let slack: f64 = self
            .own_rows()
            .map(|r| {
                let v = self.rows.value(r, qdot_v);
                let (lo, hi) = self.own_bounds(r);
                let d = (v - hi).max(lo - v).max(0.0);
                d * d
            })
            .sum();
        0.5 * self.rho * reg + 0.5 * slack
    }
}

/// Why a level solver gave no answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveFailure {
    /// The problem data hold a NaN or an infinity where a number is needed.
    NonFinite,
    /// An own row's lower bound lies above its upper bound (the row cannot be met by any slack).
    CrossedBounds,
    /// The active-set method reached its iteration cap.
    IterationLimit,
    /// The active-set method reached what the levels above it left of the step's iteration
    /// budget ([`crate::SolverConfig::step_iterations_per_level`]).
    IterationBudget,
    /// The active-set method's working set became numerically singular.
    SingularWorkingSet,
    /// The active-set method's answer failed the KKT check.
    NotCertified,
    /// The active-set method's answer passed the KKT check, but the rounding of the problem's
    /// data alone could move the optimum by more than the certificate's tolerance.
    IllConditioned,
    /// The problem's sizes are not the ones the solver was built for.
    ProblemSize,
    /// Clarabel did not solve the level; its status.
    Clarabel(::clarabel::solver::SolverStatus),
}

/// How a solve went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveStatus {
    /// Solved to full accuracy (for the active set: KKT conditions certified).
    Solved,
    /// Solved to Clarabel's reduced accuracy.
    AlmostSolved,
    /// Not solved.
    Failed(SolveFailure),
}

impl SolveStatus {
    /// Whether the solve produced an answer.
    pub fn is_solved(self) -> bool {
        !matches!(self, SolveStatus::Failed(_))
    }
}

/// What one solver call did.
#[derive(Clone, Copy, Debug)]
pub struct SolveResult {
    /// Status.
    pub status: SolveStatus,
    /// Iterations: linear solves of the working set (active set) or interior-point iterations.
    pub iterations: u32,
    /// Whether the answer was reached from the previous step's working set (active set only).
    pub hot_started: bool,
    /// Constraints in the final working set (active set only; 0 for Clarabel).
    pub working_set: usize,
}

impl SolveResult {
    fn failed(failure: SolveFailure) -> SolveResult {
        SolveResult {
            status: SolveStatus::Failed(failure),
            iterations: 0,
            hot_started: false,
            working_set: 0,
        }
    }
}

/// A solver of one level's QP. Implementations keep their buffers (and any warm-start state)
/// from step to step, and do not allocate after the first solve.
pub trait LevelSolver {
    /// Solves `problem`, writing `q̇_v` into `qdot_v`. `start` is a point that satisfies the
    /// hard constraints (the solution of the level above, or 0 for the first level), which a
    /// solver may start from.
    fn solve(
        &mut self,
        problem: &LevelProblem<'_>,
        start: &[f64],
        qdot_v: &mut [f64],
    ) -> SolveResult;

    /// Limits the next solve to `iterations` (at least one; an iterative solver without such a
    /// limit ignores it): what the step's iteration budget leaves the level.
    fn limit_next_solve(&mut self, iterations: u32) {
        let _ = iterations;
    }
}

/// A retried level holds the levels above this many times more loosely: a lower level's feasible
/// set can be thinner than Clarabel's tolerance (a nearly empty tank pins joints).
pub const RELAXED_HOLD_FACTOR: f64 = 100.0;

/// How one level was solved this step.
#[derive(Clone, Copy, Debug)]
pub struct LevelOutcome {
    /// The final status.
    pub status: SolveStatus,
    /// The solver whose answer the level uses (the last one tried when none solved it).
    pub solver: SolverKind,
    /// Why the active-set method handed the level to Clarabel, if it did.
    pub active_set_failure: Option<SolveFailure>,
    /// Whether the level was solved only with the hold band widened by [`RELAXED_HOLD_FACTOR`]
    /// (false when the relaxed retry failed too).
    pub relaxed: bool,
    /// Iterations of every attempt.
    pub iterations: u32,
    /// The active set's share of [`LevelOutcome::iterations`]: what the level spent of the
    /// step's iteration budget.
    pub active_set_iterations: u32,
    /// See [`SolveResult::hot_started`].
    pub hot_started: bool,
    /// See [`SolveResult::working_set`].
    pub working_set: usize,
    /// Wall time of all attempts (s).
    pub seconds: f64,
}

/// The shape of one level's QP: what a solver for it is built for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LevelShape {
    /// Joints n.
    pub joints: usize,
    /// The level's own rows.
    pub own_rows: usize,
    /// The held rows of the levels above.
    pub held_rows: usize,
}

/// One level's QP with its solvers and the policy between them.
pub struct LevelQp {
    own: Range<usize>,
    config: SolverConfig,
    /// The solver tried first.
    active_set: ActiveSetSolver,
    clarabel: ClarabelSolver,
    /// The level's `q̇_v`, valid after a successful solve.
    pub solution: Vec<f64>,
}

impl LevelQp {
    /// The QP of the level whose own rows are `rows.kinds[own]`, holding all rows before them.
    pub fn new(rows: &Rows, own: Range<usize>, config: &SolverConfig) -> LevelQp {
        let n = rows.a.ncols();
        LevelQp {
            active_set: ActiveSetSolver::new(n, own.len(), own.start, config),
            clarabel: ClarabelSolver::new(&rows.kinds, own.clone(), n, config),
            own,
            config: config.clone(),
            solution: vec![0.0; n],
        }
    }

    /// The level's shape.
    pub fn shape(&self) -> LevelShape {
        LevelShape {
            joints: self.solution.len(),
            own_rows: self.own.len(),
            held_rows: self.own.start,
        }
    }

    /// The level's problem as its first attempt sees it.
    pub fn problem<'a>(
        &self,
        rows: &'a Rows,
        rho: f64,
        joint_bounds: &'a [Interval],
    ) -> LevelProblem<'a> {
        LevelProblem::new(
            rows,
            self.own.clone(),
            rho,
            self.config.hold_tolerance,
            joint_bounds,
        )
    }

    /// Builds the level's Clarabel solver for `rows` and `joint_bounds` (what its first solve
    /// would do), so that no step builds it; the SPG does this when it is built. Returns whether
    /// the data were usable (where not, the first solve tries again).
    pub fn prepare(&mut self, rows: &Rows, rho: f64, joint_bounds: &[Interval]) -> bool {
        let n = self.solution.len();
        if rows.a.ncols() != n || rows.a.nrows() < self.own.end || joint_bounds.len() != n {
            return false;
        }
        let problem = self.problem(rows, rho, joint_bounds);
        self.clarabel.prepare(&problem)
    }

    /// Solves the level for this step's rows and joint bounds, starting from `start` (the level
    /// above's `q̇_v`). On success the level's `q̇_v` is in [`LevelQp::solution`], its rows'
    /// optimal slacks are written into `rows.slack`, and the held rows' bands are widened where
    /// the answer needed more (see [`Rows::hold`]).
    ///
    /// The attempts, until one solves the level: the active set (unless Clarabel is configured
    /// for every level) within `iteration_budget` working-set solves (or its own cap, if that is
    /// less), Clarabel; then, for a level with held rows, both again with the hold
    /// band [`RELAXED_HOLD_FACTOR`] times wider.
    pub fn solve(
        &mut self,
        rows: &mut Rows,
        rho: f64,
        joint_bounds: &[Interval],
        start: &[f64],
        iteration_budget: u32,
    ) -> LevelOutcome {
        let clock = Instant::now();
        let mut outcome = LevelOutcome {
            status: SolveStatus::Failed(SolveFailure::ProblemSize),
            solver: self.config.kind,
            active_set_failure: None,
            relaxed: false,
            iterations: 0,
            active_set_iterations: 0,
            hot_started: false,
            working_set: 0,
            seconds: 0.0,
        };
        let n = self.solution.len();
        if rows.a.ncols() != n
            || rows.a.nrows() < self.own.end
            || joint_bounds.len() != n
            || start.len() != n
        {
            outcome.seconds = clock.elapsed().as_secs_f64();
            return outcome;
        }
        let normal = self.problem(rows, rho, joint_bounds);
        // Clarabel is built with the SPG ([`LevelQp::prepare`]), or here should that have found
        // the data unusable (or ρ changed), so that a hand-off later analyses nothing.
        self.clarabel.prepare(&normal);
        self.active_set.limit_next_solve(iteration_budget);
        self.attempt(&normal, start, &mut outcome);
        // Only a level with held rows above it can be relaxed.
        if !outcome.status.is_solved() && self.own.start > 0 {
            let relaxed = LevelProblem::new(
                rows,
                self.own.clone(),
                rho,
                RELAXED_HOLD_FACTOR * self.config.hold_tolerance,
                joint_bounds,
            );
            self.attempt(&relaxed, start, &mut outcome);
            outcome.relaxed = outcome.status.is_solved();
        }
        if outcome.status.is_solved() {
            let band = if outcome.relaxed {
                RELAXED_HOLD_FACTOR * self.config.hold_tolerance
            } else {
                self.config.hold_tolerance
            };
            self.widen_holds(rows, band);
            self.write_slacks(rows);
        }
        outcome.seconds = clock.elapsed().as_secs_f64();
        outcome
    }

    /// The active set (where configured), then Clarabel, on one problem.
    fn attempt(&mut self, problem: &LevelProblem<'_>, start: &[f64], outcome: &mut LevelOutcome) {
        if self.config.kind == SolverKind::ActiveSet {
            let r = self.active_set.solve(problem, start, &mut self.solution);
            outcome.absorb(&r, SolverKind::ActiveSet);
            if let SolveStatus::Failed(why) = r.status {
                outcome.active_set_failure.get_or_insert(why);
            }
        }
        if !outcome.status.is_solved() {
            let r = self.clarabel.solve(problem, start, &mut self.solution);
            outcome.absorb(&r, SolverKind::Clarabel);
        }
    }

    /// After a solve with the hold band `hold_tolerance`, the held rows' bands for the levels
    /// below: at least that band, and wide enough to contain what the solution achieves (a
    /// solver's answer may leave the band by its own tolerance), so that the level below starts
    /// from a feasible point.
    fn widen_holds(&self, rows: &mut Rows, hold_tolerance: f64) {
        for r in 0..self.own.start {
            let mut hold = rows.hold[r].max(hold_tolerance * rows.scale[r]);
            let achieved = rows.value(r, &self.solution);
            let (lo, hi) = (rows.lower[r] + rows.slack[r], rows.upper[r] + rows.slack[r]);
            if achieved < lo - hold {
                hold = lo - achieved;
            } else if achieved > hi + hold {
                hold = achieved - hi;
            }
            rows.hold[r] = if hold > self.config.hold_tolerance * rows.scale[r] {
                hold
            } else {
                0.0
            };
        }
    }

    /// The optimal slack as the solution actually achieves it, `s* = A q̇* − clamp(A q̇*, β_m,
    /// β_M)`: lower levels then hold exactly what this level reached, not a solver's slack
    /// variable (which agrees only to the solver's tolerance).
    fn write_slacks(&self, rows: &mut Rows) {
        for r in self.own.clone() {
            let achieved = rows.value(r, &self.solution);
            let (lo, hi) = (rows.lower[r], rows.upper[r]);
            // max/min rather than f64::clamp, which panics on crossed bounds.
            rows.slack[r] = achieved - achieved.max(lo).min(hi);
            rows.scale[r] = 1.0 + achieved.abs();
            rows.hold[r] = 0.0;
        }
    }
}

impl LevelOutcome {
    fn absorb(&mut self, r: &SolveResult, solver: SolverKind) {
        self.status = r.status;
        self.solver = solver;
        self.iterations += r.iterations;
        if solver == SolverKind::ActiveSet {
            self.active_set_iterations += r.iterations;
        }
        self.hot_started = r.hot_started;
        self.working_set = r.working_set;
    }
}
