//! The QP of one priority level (eqs. 10–13), assembled in Clarabel's standard form and solved
//! in place step after step.
//!
//! Unknowns `x = (q̇_v, s)`, `q̇_v ∈ Rⁿ`, slack `s ∈ Rᵐ` of the level's own m rows:
//! ```text
//! min ½ sᵀs + ½ρ q̇_vᵀq̇_v                                       (10)
//! s.t. β_m ≤ A q̇_v − s ≤ β_M            own rows, soft           (11)
//!      β̄_m + s̄* ≤ Ā q̇_v ≤ β̄_M + s̄*      higher levels, hard      (12)
//!      q̇_vm ≤ q̇_v ≤ q̇_vM                joint limits and tank    (13)
//! ```
//! Own equality rows (`β_m = β_M`) go into Clarabel's zero cone; everything else is a row of the
//! non-negative cone `Gx ≤ h`. A solved level's slack `s̄*` is recomputed from its solution
//! (`A q̇* − clamp(A q̇*, β_m, β_M)`), so lower levels hold exactly what it achieved, widened by
//! `hold_tolerance · (1 + |A q̇*|)` so that the feasible set keeps an interior for the
//! interior-point method (the SPG retries a failed lower level once with a hundred times that
//! tolerance).
//!
//! The sparsity pattern is fixed when the level is built. The solver is created on the first
//! solve (so its equilibration sees real data) and then only updated in place
//! (`update_A`, `update_b`): Clarabel has no warm start, but reuses its factorisation structure.
//!
//! Solver settings: presolve off (it would forbid in-place updates), iterative refinement off and
//! gap/feasibility tolerances of 1e-7 — on the five-level Table I stack this halves the step time
//! against Clarabel's defaults while changing the solution by less than 1e-7 (`benches/spg_step.rs`).

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

use crate::limits::Interval;
use crate::task::RowKind;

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
    /// `1 + |A q̇*|` of each solved row: the hold tolerance is relative to it.
    pub scale: Vec<f64>,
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
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum Constraint {
    OwnEq(usize),
    OwnUpper(usize),
    OwnLower(usize),
    HeldUpper(usize),
    HeldLower(usize),
    JointUpper(usize),
    JointLower(usize),
}

/// How one level's solve went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved to full accuracy.
    Solved,
    /// Solved to Clarabel's reduced accuracy.
    AlmostSolved,
    /// Not solved: the status Clarabel reported.
    Failed(SolverStatus),
}

/// The outcome of [`LevelQp::solve`].
#[derive(Clone, Copy, Debug)]
pub struct QpResult {
    /// Solver status.
    pub status: QpStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall time of assembly and solve (s).
    pub seconds: f64,
}

/// One level's QP with its fixed structure and its solver.
pub struct LevelQp {
    n: usize,
    offset: usize,
    m: usize,
    constraints: Vec<Constraint>,
    num_eq: usize,
    colptr: Vec<usize>,
    entries: Vec<usize>,
    nzval: Vec<f64>,
    b: Vec<f64>,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    hold_tolerance: f64,
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    /// The level's `q̇_v`, valid after a successful solve.
    pub solution: Vec<f64>,
}

impl LevelQp {
    /// The QP of the level whose own rows are `rows.kinds[offset .. offset + m]`, holding all rows
    /// before `offset`.
    pub fn new(
        rows: &Rows,
        offset: usize,
        m: usize,
        n: usize,
        rho: f64,
        hold_tolerance: f64,
        max_iterations: u32,
    ) -> LevelQp {
        let mut constraints = Vec::new();
        for r in 0..m {
            if rows.kinds[offset + r] == RowKind::Equality {
                constraints.push(Constraint::OwnEq(r));
            }
        }
        let num_eq = constraints.len();
        for r in 0..m {
            let kind = rows.kinds[offset + r];
            if kind != RowKind::Equality {
                if kind.has_upper() {
                    constraints.push(Constraint::OwnUpper(r));
                }
                if kind.has_lower() {
                    constraints.push(Constraint::OwnLower(r));
                }
            }
        }
        for r in 0..offset {
            let kind = rows.kinds[r];
            if kind.has_upper() {
                constraints.push(Constraint::HeldUpper(r));
            }
            if kind.has_lower() {
                constraints.push(Constraint::HeldLower(r));
            }
        }
        for j in 0..n {
            constraints.push(Constraint::JointUpper(j));
            constraints.push(Constraint::JointLower(j));
        }
        // Column-major pattern: q̇_v columns touch every task row and their own joint rows;
        // slack column k touches the rows of own row k.
        let mut colptr = vec![0];
        let mut entries = Vec::new();
        for col in 0..n + m {
            for (c, con) in constraints.iter().enumerate() {
                let touches = match *con {
                    Constraint::OwnEq(r) | Constraint::OwnUpper(r) | Constraint::OwnLower(r) => {
                        col < n || col - n == r
                    }
                    Constraint::HeldUpper(_) | Constraint::HeldLower(_) => col < n,
                    Constraint::JointUpper(j) | Constraint::JointLower(j) => col == j,
                };
                if touches {
                    entries.push(c);
                }
            }
            colptr.push(entries.len());
        }
        let diag: Vec<f64> = (0..n + m).map(|i| if i < n { rho } else { 1.0 }).collect();
        let p = CscMatrix::new(
            n + m,
            n + m,
            (0..=n + m).collect(),
            (0..n + m).collect(),
            diag,
        );
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .max_iter(max_iterations)
            .iterative_refinement_enable(false)
            .tol_gap_abs(1e-7)
            .tol_gap_rel(1e-7)
            .tol_feas(1e-7)
            .build()
            .expect("valid Clarabel settings");
        LevelQp {
            n,
            offset,
            m,
            nzval: vec![0.0; entries.len()],
            b: vec![0.0; constraints.len()],
            constraints,
            num_eq,
            colptr,
            entries,
            p,
            q: vec![0.0; n + m],
            hold_tolerance,
            settings,
            solver: None,
            solution: vec![0.0; n],
        }
    }

    /// The hold tolerance this level was built with.
    pub fn hold_tolerance(&self) -> f64 {
        self.hold_tolerance
    }

    /// Number of constraint rows handed to Clarabel.
    pub fn num_constraints(&self) -> usize {
        self.constraints.len()
    }

    fn fill(&mut self, rows: &Rows, bounds: &[Interval], tol: f64) {
        let (n, off) = (self.n, self.offset);
        for col in 0..n + self.m {
            for k in self.colptr[col]..self.colptr[col + 1] {
                let con = self.constraints[self.entries[k]];
                self.nzval[k] = match con {
                    Constraint::OwnEq(r) | Constraint::OwnUpper(r) if col < n => {
                        rows.a[(off + r, col)]
                    }
                    Constraint::OwnLower(r) if col < n => -rows.a[(off + r, col)],
                    Constraint::OwnEq(_) | Constraint::OwnUpper(_) => -1.0,
                    Constraint::OwnLower(_) => 1.0,
                    Constraint::HeldUpper(r) => rows.a[(r, col)],
                    Constraint::HeldLower(r) => -rows.a[(r, col)],
                    Constraint::JointUpper(_) => 1.0,
                    Constraint::JointLower(_) => -1.0,
                };
            }
        }
        for (b, con) in self.b.iter_mut().zip(&self.constraints) {
            *b = match *con {
                Constraint::OwnEq(r) => rows.upper[off + r],
                Constraint::OwnUpper(r) => rows.upper[off + r],
                Constraint::OwnLower(r) => -rows.lower[off + r],
                Constraint::HeldUpper(r) => rows.upper[r] + rows.slack[r] + tol * rows.scale[r],
                Constraint::HeldLower(r) => -(rows.lower[r] + rows.slack[r] - tol * rows.scale[r]),
                Constraint::JointUpper(j) => bounds[j].upper,
                Constraint::JointLower(j) => -bounds[j].lower,
            };
        }
    }

    /// Solves the level for this step's rows and joint bounds. On success the level's `q̇_v` is
    /// in [`LevelQp::solution`] and its rows' optimal slacks are written into `rows.slack`.
    pub fn solve(&mut self, rows: &mut Rows, bounds: &[Interval]) -> QpResult {
        self.solve_holding(rows, bounds, self.hold_tolerance)
    }

    /// [`LevelQp::solve`] with another hold tolerance for the higher levels' rows.
    pub fn solve_holding(
        &mut self,
        rows: &mut Rows,
        bounds: &[Interval],
        hold_tolerance: f64,
    ) -> QpResult {
        let start = Instant::now();
        self.fill(rows, bounds, hold_tolerance);
        if !(self.nzval.iter().chain(&self.b).all(|v| v.is_finite())) {
            return QpResult {
                status: QpStatus::Failed(SolverStatus::NumericalError),
                iterations: 0,
                seconds: start.elapsed().as_secs_f64(),
            };
        }
        let solver = match &mut self.solver {
            Some(solver) => {
                let updated =
                    solver.update_A(&self.nzval).is_ok() && solver.update_b(&self.b).is_ok();
                if !updated {
                    return QpResult {
                        status: QpStatus::Failed(SolverStatus::NumericalError),
                        iterations: 0,
                        seconds: start.elapsed().as_secs_f64(),
                    };
                }
                solver
            }
            None => {
                let a = CscMatrix::new(
                    self.constraints.len(),
                    self.n + self.m,
                    self.colptr.clone(),
                    self.entries.clone(),
                    self.nzval.clone(),
                );
                let cones = [
                    SupportedConeT::ZeroConeT(self.num_eq),
                    SupportedConeT::NonnegativeConeT(self.constraints.len() - self.num_eq),
                ];
                match DefaultSolver::new(
                    &self.p,
                    &self.q,
                    &a,
                    &self.b,
                    &cones,
                    self.settings.clone(),
                ) {
                    Ok(solver) => self.solver.insert(solver),
                    Err(_) => {
                        return QpResult {
                            status: QpStatus::Failed(SolverStatus::NumericalError),
                            iterations: 0,
                            seconds: start.elapsed().as_secs_f64(),
                        };
                    }
                }
            }
        };
        solver.solve();
        let sol = &solver.solution;
        let status = match sol.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            other => QpStatus::Failed(other),
        };
        let finite = sol.x.iter().all(|v| v.is_finite());
        let status = if finite {
            status
        } else {
            QpStatus::Failed(SolverStatus::NumericalError)
        };
        if !matches!(status, QpStatus::Failed(_)) {
            self.solution.copy_from_slice(&sol.x[..self.n]);
            // The optimal slack as the solution actually achieves it, `s* = A q̇* − clamp(A q̇*,
            // β_m, β_M)`: lower levels then hold exactly what this level reached, not the
            // solver's slack variable (which agrees only to the solver's tolerance).
            for r in self.offset..self.offset + self.m {
                let achieved: f64 = rows
                    .a
                    .row(r)
                    .iter()
                    .zip(&self.solution)
                    .map(|(a, v)| a * v)
                    .sum();
                rows.slack[r] = achieved - achieved.clamp(rows.lower[r], rows.upper[r]);
                rows.scale[r] = 1.0 + achieved.abs();
            }
        }
        QpResult {
            status,
            iterations: sol.iterations,
            seconds: start.elapsed().as_secs_f64(),
        }
    }
}
